"""Smooth stand-ins for the kinks of the seed model (C-infinity, so IPOPT's second derivatives exist)."""

from __future__ import annotations

import casadi as ca


def ramp(x, eps):
    """Smooth max(x, 0): (x + sqrt(x^2 + eps^2)) / 2, within eps/2 of the kink."""
    return 0.5 * (x + ca.sqrt(x**2 + eps**2))


def clamp01(x, eps):
    """Smooth min(max(x, 0), 1)."""
    return ramp(x, eps) - ramp(x - 1.0, eps)


def step(x, width):
    """Smooth Heaviside step, 0 -> 1 over about +-2 widths."""
    return 0.5 * (1.0 + ca.tanh(x / width))
