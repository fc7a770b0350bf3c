"""A run's controller and gravity in words, for titles, legends and reports."""

from __future__ import annotations

import numpy as np

__all__ = ["controller_words", "gravity_words"]


def controller_words(config: dict, name: str = "") -> str:
    """The controller of a resolved configuration in words, e.g. "CTC
    (mass-split model, w = 0.5)" or "PID"."""
    c = (config or {}).get("controller") or {}
    words = str(c.get("type") or name).upper()
    if c.get("model"):
        w = c.get("w")
        real = isinstance(w, (int, float)) and not isinstance(w, bool)
        words += f" ({c['model']} model" + (f", w = {w:g})" if real else ")")
    return words


def gravity_words(g) -> str:
    """Gravity direction in words: "-Y" when g lies along a base axis, "none"
    when g = 0, else the unit vector."""
    g = np.asarray(g, dtype=float)
    n = float(np.linalg.norm(g))
    if n == 0:
        return "none"
    u = g / n
    k = int(np.argmax(np.abs(u)))
    if abs(abs(u[k]) - 1.0) < 1e-9:
        return ("-" if u[k] < 0 else "+") + "XYZ"[k]
    return "(" + ", ".join(f"{v:.2f}" for v in u) + ")"
