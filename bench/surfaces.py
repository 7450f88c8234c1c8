"""Card surfaces in front of a pinhole camera at the origin looking along +Z (for bench/hardcases.py).

A Surface maps module coordinates (u, v) of a QR symbol (0..n over the symbol, u right, v down, quiet zone and
card outside) to 3-D points, flat or wrapped on a cylinder whose axis runs along the symbol's v axis, and casts
camera rays back to (u, v) in closed form (ray-plane, ray-cylinder), so frames are rendered by ray sampling and
labelled by projecting the symbol's corners.
"""
from __future__ import annotations

import numpy as np


class Surface:
    """The card in 3-D: module coordinates (u, v) (0..n over the symbol, u right, v down) <-> camera rays."""

    def __init__(self, centre, e1, e2, n_mod, m, arc_deg):
        self.c, self.e1, self.e2, self.n, self.m = centre, e1, e2, n_mod, m
        self.nrm = -np.cross(e1, e2)  # towards the camera
        self.r = (n_mod * m) / np.radians(arc_deg) if arc_deg else None  # cylinder radius, axis along e2

    def point(self, u, v):
        du, dv = (np.asarray(u, float) - self.n / 2) * self.m, (np.asarray(v, float) - self.n / 2) * self.m
        if self.r is None:
            return self.c + du[..., None] * self.e1 + dv[..., None] * self.e2
        th = du / self.r
        return (self.c + (self.r * np.sin(th))[..., None] * self.e1 + (self.r * (np.cos(th) - 1))[..., None] * self.nrm
                + dv[..., None] * self.e2)

    def uv(self, xs, ys):
        """Module coordinates where the rays (xs, ys, 1) first hit the surface; NaN where they miss. Dot products
        are taken term by term so that broadcast ray grids are never expanded to (..., 3) arrays."""
        def dot(v):
            return xs * v[0] + ys * v[1] + v[2]
        if self.r is None:
            t = (self.c @ self.nrm) / dot(self.nrm)
            return (self.n / 2 + (t * dot(self.e1) - self.c @ self.e1) / self.m,
                    self.n / 2 + (t * dot(self.e2) - self.c @ self.e2) / self.m)
        a = self.c - self.r * self.nrm  # a point on the axis; o: camera - axis, across the axis
        o = -a - (-a @ self.e2) * self.e2
        de2 = dot(self.e2)
        qa, qb, qc = xs * xs + ys * ys + 1 - de2 * de2, 2 * dot(o), o @ o - self.r ** 2
        disc = qb * qb - 4 * qa * qc
        t = (-qb - np.sqrt(np.where(disc >= 0, disc, np.nan))) / (2 * qa)
        th = np.arctan2(t * dot(self.e1) - a @ self.e1, t * dot(self.nrm) - a @ self.nrm)
        return self.n / 2 + th * self.r / self.m, self.n / 2 + (t * de2 - a @ self.e2) / self.m


def project(p, f, pp):
    """Pixel coordinates (pixel centres at integers, OpenCV's convention) of camera-frame points p (..., 3)."""
    return np.stack([f * p[..., 0] / p[..., 2] + pp[0], f * p[..., 1] / p[..., 2] + pp[1]], -1)


def outline(s: Surface, box, k=24):
    """Frame points along the card's border (sampled: curved on a cylinder)."""
    u0, v0, u1, v1 = box
    t = np.linspace(0, 1, k)
    us = np.concatenate([u0 + (u1 - u0) * t, np.full(k, u1), u1 - (u1 - u0) * t, np.full(k, u0)])
    vs = np.concatenate([np.full(k, v0), v0 + (v1 - v0) * t, np.full(k, v1), v1 - (v1 - v0) * t])
    return s.point(us, vs)


def basis(rng, tilt_deg):
    """The symbol's u and v axes in 3-D: a random in-plane rotation, then tilted by tilt_deg about a random
    in-plane axis (0 deg: facing the camera)."""
    a = rng.uniform(0, 2 * np.pi)
    e1, e2 = np.array([np.cos(a), np.sin(a), 0.0]), np.array([-np.sin(a), np.cos(a), 0.0])
    b = rng.uniform(0, np.pi)
    k, t = np.array([np.cos(b), np.sin(b), 0.0]), np.radians(tilt_deg)

    def rot(v):  # Rodrigues about the in-plane axis k
        return v * np.cos(t) + np.cross(k, v) * np.sin(t) + k * (k @ v) * (1 - np.cos(t))
    return rot(e1), rot(e2)
