"""What the viewer adds to viser's page: slider names for screen readers, keys, widths,
and a report that the panel has been drawn.

viser 1.1 has no option for five things the viewer needs, so the panel
carries one small HTML element (:data:`PAGE_HTML`, added with
``gui.add_html``) with a style sheet and a script. Once per page:

- every slider thumb (``role="slider"``) gets an ``aria-label``: its row's label
  (viser leaves it empty, so a screen reader announces only "slider");
- an arrow key pressed on a focused slider moves the slider only: the key
  event stops at the page body, before viser's camera listener on the
  document, which would also orbit the camera;
- the number box beside each slider is wide enough for a value such as
  -2.55395 (viser fixes it at 3 rem, which clips it);
- "copy q" and "copy tool pose" put the line the server shows in the page's
  clipboard (viser gives the server no access to it).

Each time the panel is built (a first load, a reconnection), once the browser
has painted it (two animation frames later), the script clicks the panel's one
button with an empty label, which the style sheet hides: the viewer's
"panel drawn" signal (:data:`DRAWN_LABEL`). The viewer sends the 3-D scene then,
so that viser's client, which builds the scene in one long task, paints the
panel first. The script clicks a second time once frames run again after that
long task (a gap of over 150 ms between animation frames, then three frames;
or 10 s after the first click): "scene drawn", after which the viewer starts
its CPU-heavy background work.
"""

from __future__ import annotations

__all__ = ["DRAWN_LABEL", "PAGE_HTML"]

#: the label of the hidden button the page clicks once it has drawn the panel
DRAWN_LABEL = ""

# "copy q" and "copy tool pose": once the server has put the line in the "copied" box
# (starting "q = [" or "T = ["; or 1.5 s after the click, the box unchanged when the same
# line is copied again), the page writes it to the clipboard: the Clipboard API in a
# secure context (loopback), else a selected text area and execCommand('copy'), both
# within the click's user activation. window.__redundancyCopied holds the last line.
_COPY = (
    "function copiedBox(){var l=[...document.querySelectorAll('label')].find(function(e){"
    "return e.textContent.trim()==='copied';});var e=l;"
    "while(e&&!(e.querySelector&&e.querySelector('input')))e=e.parentElement;"
    "return e?e.querySelector('input'):null;}"
    "function put(v){window.__redundancyCopied=v;function old(){var a=document.createElement"
    "('textarea');a.value=v;a.style.position='fixed';a.style.opacity='0';"
    "document.body.appendChild(a);a.select();try{document.execCommand('copy');}catch(e){}"
    "a.remove();}"
    "if(navigator.clipboard&&window.isSecureContext)navigator.clipboard.writeText(v)"
    ".catch(old);else old();}"
    "document.addEventListener('click',function(ev){var b=ev.target&&ev.target.closest&&"
    "ev.target.closest('button');if(!b)return;var t=b.textContent.trim();"
    "var pre=t==='copy q'?'q = [':t==='copy tool pose'?'T = [':null;if(!pre)return;"
    "var bx=copiedBox(),before=bx?bx.value:'',t0=performance.now();"
    "(function poll(){var x=copiedBox(),v=x?x.value:'',late=performance.now()-t0>1500;"
    "if(v.indexOf(pre)===0&&(v!==before||late))put(v);"
    "else if(!late)setTimeout(poll,30);})();},true);"
)

_SCRIPT = (
    "(function(){function drawn(k){var b=null;"
    "document.querySelectorAll('button .mantine-Button-label:empty').forEach(function(l){"
    "b=l.closest('button');});"
    "if(b)requestAnimationFrame(function(){requestAnimationFrame(function(){b.click();"
    "var t0=performance.now(),last=t0,gap=false,after=0;function watch(){var t=performance.now();"
    "if(t-last>150)gap=true;else if(gap)after++;last=t;"
    "if((gap&&after>=3)||t-t0>10000)b.click();else requestAnimationFrame(watch);}"
    "requestAnimationFrame(watch);});});"
    "else if(k<300)requestAnimationFrame(function(){drawn(k+1);});}drawn(0);"
    "if(window.__redundancyPage)return;window.__redundancyPage=1;"
    "function name(){document.querySelectorAll('[role=slider]').forEach(function(t){"
    "if(t.getAttribute('aria-label'))return;var e=t,l=null;"
    "while(e&&!l){e=e.parentElement;if(e&&e.id){l=document.querySelector("
    "'label[for=&quot;'+e.id+'&quot;]');}}"
    "if(l)t.setAttribute('aria-label',l.textContent.trim());});}"
    "new MutationObserver(name).observe(document.body,{childList:true,subtree:true});name();"
    "document.body.addEventListener('keydown',function(ev){var t=ev.target;"
    "if(t&&t.getAttribute&&t.getAttribute('role')==='slider'&&ev.key.indexOf('Arrow')===0)"
    "ev.stopPropagation();});"
    f"{_COPY}}})();"
)

# a 1 x 1 transparent GIF whose onload runs the script (a <script> element put in
# with innerHTML does not run; an element's load handler does)
_PIXEL = "data:image/gif;base64,R0lGODlhAQABAIAAAAAAAP///yH5BAEAAAAALAAAAAABAAEAAAIBRAA7"

#: the hints (viser's tooltips, above their control and over the row above it: the law's
#: over the follow checkbox, the self-motion slider's over the ellipsoid menu) are put
#: beside the panel, centred on their control's row, on a window wide enough for the side
#: panel (viser's medium panel is 320 px wide, 15 px from the edge); a slider's value bubble while dragged (over the row above too) is not drawn:
#: the number box beside the slider shows the value
_HINTS_CSS = (
    "@media (min-width:700px){.mantine-Tooltip-tooltip{left:auto!important;"
    "right:345px!important;translate:0 calc(50% + 20px)}"
    ".mantine-Tooltip-arrow{display:none!important}}"
    ".mantine-Slider-label{display:none!important}"
)

PAGE_HTML = (
    f"<style>{_HINTS_CSS}.mantine-NumberInput-root{{width:4.4rem!important}}"
    ".mantine-NumberInput-input{font-size:0.72rem!important}"
    "div:has(> button .mantine-Button-label:empty){display:none!important}</style>"
    f'<img alt="" width="1" height="1" style="position:absolute" src="{_PIXEL}" '
    f'onload="{_SCRIPT}">'
)
