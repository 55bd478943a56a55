"""A legend drawn over a Meshcat HTML replay: which layers it has (toggle them in the
scene tree of Meshcat's controls) and what the colours mean.

Meshcat has no legend of its own, so the legend is a small fixed box added to
the replay's page; it needs no script and no network.
"""

from __future__ import annotations

import html

BOX_STYLE = ("position:fixed;left:10px;bottom:10px;z-index:10;max-width:460px;"
             "background:rgba(255,255,255,0.88);border:1px solid #999;border-radius:4px;"
             "padding:6px 9px;font:12px system-ui,sans-serif;color:#222")
GRADIENT = "background:linear-gradient(to right,rgb(0,255,26),rgb(255,0,26))"


def with_legend(page: str, title: str, layers: dict[str, str],
                cost_range: tuple[float, float] | None = None) -> str:
    """``page`` (a Meshcat StaticHtml) with a legend box before ``</body>``."""
    rows = "".join(f"<div><b>{html.escape(name)}</b>: {html.escape(text)}</div>"
                   for name, text in layers.items())
    scale = ""
    if cost_range is not None:
        lo, hi = cost_range
        scale = (f'<div style="margin-top:4px">cost <span>{lo:.3g}</span> '
                 f'<span style="display:inline-block;width:120px;height:9px;{GRADIENT}">'
                 f"</span> <span>{hi:.3g}</span> (lower is better)</div>")
    box = (f'<div id="binpick-legend" style="{BOX_STYLE}"><div><b>{html.escape(title)}'
           f"</b> (layers toggle in Meshcat's scene tree, under the controls)</div>"
           f"{rows}{scale}</div>")
    at = page.rfind("</body>")
    return page[:at] + box + page[at:] if at >= 0 else page + box
