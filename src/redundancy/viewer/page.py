"""What the viewer adds to viser's page: slider names for screen readers, keys, widths.

viser 1.1 has no option for three things the viewer needs, so the panel
carries one small HTML element (:data:`PAGE_HTML`, added with
``gui.add_html``) with a style sheet and a script that runs once per page:

- every slider thumb (``role="slider"``) gets an ``aria-label``: its row's label
  (viser leaves it empty, so a screen reader announces only "slider");
- an arrow key pressed on a focused slider moves the slider only: the key
  event stops at the page body, before viser's camera listener on the
  document, which would also orbit the camera;
- the number box beside each slider is wide enough for a value such as
  -2.55395 (viser fixes it at 3 rem, which clips it).
"""

from __future__ import annotations

__all__ = ["PAGE_HTML"]

_SCRIPT = (
    "(function(){if(window.__redundancyPage)return;window.__redundancyPage=1;"
    "function name(){document.querySelectorAll('[role=slider]').forEach(function(t){"
    "if(t.getAttribute('aria-label'))return;var e=t,l=null;"
    "while(e&&!l){e=e.parentElement;if(e&&e.id){l=document.querySelector("
    "'label[for=&quot;'+e.id+'&quot;]');}}"
    "if(l)t.setAttribute('aria-label',l.textContent.trim());});}"
    "new MutationObserver(name).observe(document.body,{childList:true,subtree:true});name();"
    "document.body.addEventListener('keydown',function(ev){var t=ev.target;"
    "if(t&&t.getAttribute&&t.getAttribute('role')==='slider'&&ev.key.indexOf('Arrow')===0)"
    "ev.stopPropagation();});})();"
)

# a 1 x 1 transparent GIF whose onload runs the script (a <script> element put in
# with innerHTML does not run; an element's load handler does)
_PIXEL = "data:image/gif;base64,R0lGODlhAQABAIAAAAAAAP///yH5BAEAAAAALAAAAAABAAEAAAIBRAA7"

PAGE_HTML = (
    "<style>.mantine-NumberInput-root{width:4.4rem!important}"
    ".mantine-NumberInput-input{font-size:0.72rem!important}</style>"
    f'<img alt="" width="1" height="1" style="position:absolute" src="{_PIXEL}" '
    f'onload="{_SCRIPT}">'
)
