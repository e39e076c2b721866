# pre-commit install   (once per clone; needs the dev extra: pip install -e ".[dev]")
# pre-commit run --all-files
# The hooks run the ruff and mypy installed in the environment (language: system),
# so they use the versions pinned in pyproject.toml and need no download.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check --fix
        language: system
        types: [python]
        files: ^(src|tests|benchmarks|examples|docs)/
      - id: ruff-format
        name: ruff format
        entry: ruff format
        language: system
        types: [python]
        files: ^(src|tests|benchmarks|examples|docs)/
      - id: mypy
        name: mypy --strict (src/redundancy, configured in pyproject.toml)
        entry: mypy
        language: system
        types: [python]
        files: ^src/
        pass_filenames: false
