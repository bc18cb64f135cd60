"""The HTML pages the programs write (report, evaluation, validation, campaign summary): one frame and style."""

from __future__ import annotations

import html

STYLE = ("body{font-family:sans-serif;max-width:1400px;margin:auto}img{max-width:100%}"
         "td,th{padding:2px 8px;text-align:left}")


def html_page(title: str, body: str, *, style: str = "") -> str:
    """A whole page: ``title`` (plain text, escaped here), ``body`` (HTML), the shared style and then ``style``."""
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
            f"<style>{STYLE}{style}</style></head><body>{body}</body></html>")


def png_image(png_base64: str, *, alt: str, element_id: str | None = None) -> str:
    """An inline PNG (base64) image element."""
    identifier = "" if element_id is None else f" id='{html.escape(element_id)}'"
    return f"<img{identifier} alt='{html.escape(alt)}' src='data:image/png;base64,{png_base64}'>"
