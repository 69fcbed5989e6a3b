"""Two fixes for the theme's JavaScript, so that a first visit leaves the browser console clean.

* sphinx-thebe registers its inline configuration script twice on a page, and the
  second ``const THEBE_JS_URL`` declaration is a SyntaxError: keep one copy of
  each identical inline script.
* The theme's head script sets ``data-mode`` from ``localStorage`` and leaves it
  empty on a first visit, which pydata-sphinx-theme reports as an invalid mode:
  default it to ``auto`` (follow the system's light or dark setting), which is
  what the theme then falls back to anyway.
"""

from __future__ import annotations

DEFAULT_MODE = 'if (!document.documentElement.dataset.mode) { document.documentElement.dataset.mode = "auto"; }'


def _dedupe_inline_scripts(app, pagename, templatename, context, doctree):
    scripts = context.get("script_files")
    if not scripts:
        return
    seen, kept = set(), []
    for script in scripts:
        body = getattr(script, "attributes", {}).get("body") if not isinstance(script, str) else None
        if body:
            if body in seen:
                continue
            seen.add(body)
        kept.append(script)
    scripts[:] = kept


def setup(app):
    app.add_js_file(None, body=DEFAULT_MODE, priority=100)
    app.connect("html-page-context", _dedupe_inline_scripts, priority=900)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
