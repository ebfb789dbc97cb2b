"""Study: straight-arm chains whose pins lie exactly on the star shelf's shapes (session 6).

Not part of the package: it records how designs/README.md's session-6 figures were found.
Each star edge gets ``per`` straight units. Their top pins (the envelope) sit on the
target's vertices at t = 1, the extra ones sliding along their edges, and anywhere along
the source line, in order, at t = 0. The unknowns are those slides and every line's
bottom pin in both states. One least-squares problem holds:

* rigidity: each unit's pivot (where its two straight arms cross) is as far from each of
  its four pins at t = 0 as at t = 1;
* each pivot between 20 % and 80 % of both arms, lines at least ``min_line`` long and
  t = 0 pins at least ``min_pitch`` apart;
* optionally, same-layer arms of units up to 4 apart at least ``separation`` apart
  between centre lines at t = 0 and t = 1, its weight raised in stages.

    python designs/tools/straight_chain_study.py                  # exact, 2e-4 mm
    python designs/tools/straight_chain_study.py --separation 21  # rigidity gives way

The second takes a few minutes (finite-difference Jacobians).

Session 7 made the exact chain part of the package (``[topology] method = "line-chain"``,
:mod:`scissorfab.core.construction.line_chain`, whose pivots and normals this script uses) and built
the star shelf on four layers; this script stays for the separation study.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from scissorfab.core.model.assembly import assemble
from scissorfab.core.model.geometry import cross2
from scissorfab.core.construction.line_chain import normals, pivots
from scissorfab.core.optimisation.separation import SameLayerPairs, deployed_pins, segment_distance
from scissorfab.core.kinematics.simulate import simulate
from scissorfab.io.design_file import read_design

DESIGN = Path(__file__).resolve().parents[1] / "line-star-shelf.toml"
FRACTION, REACH, HINGE = 0.2, 4, 100.0


class Chain:
    """The unknowns' layout and the residual for ``per`` units on every target edge."""

    def __init__(self, source, target, per, *, u0, u1, min_line, min_pitch, separation):
        self.s, self.t, self.per = source, target, per
        self.n_units = per * (len(target) - 1)
        self.u0, self.u1 = u0, u1
        self.min_line, self.min_pitch, self.separation = min_line, min_pitch, separation
        self.weight = 0.0

    def unpack(self, x):
        m, per, t = self.n_units, self.per, self.t
        slide0, k = x[:m - 1], m - 1
        slide1 = x[k:k + (len(t) - 1) * (per - 1)].reshape(len(t) - 1, per - 1)
        bottom = x[k + slide1.size:].reshape(2, m + 1, 2)
        a, b = self.s[0], self.s[-1]
        top0 = np.vstack([a, a + slide0[:, None] * (b - a), b])
        rows = [t[0]]
        for j in range(len(t) - 1):
            rows += [t[j] + f * (t[j + 1] - t[j]) for f in slide1[j]] + [t[j + 1]]
        return top0, np.array(rows), bottom

    def start(self):
        edge = np.linalg.norm(np.diff(self.t, axis=0), axis=1)
        along = np.concatenate([[0.0], np.cumsum(np.repeat(edge / self.per, self.per))])
        slide0 = along[1:-1] / along[-1]
        slide1 = np.tile(np.arange(1, self.per) / self.per, (len(self.t) - 1, 1))
        x = np.concatenate([slide0, slide1.ravel(), np.zeros(4 * (self.n_units + 1))])
        top0, top1, _ = self.unpack(x)
        bottom = [top0 + self.u0 * normals(top0), top1 + self.u1 * normals(top1)]
        return np.concatenate([slide0, slide1.ravel(), np.ravel(bottom)])

    def rigidity(self, x):
        top0, top1, bottom = self.unpack(x)
        reach = []
        for top, bot in ((top0, bottom[0]), (top1, bottom[1])):
            o = pivots(top, bot)[0]
            reach.append(np.linalg.norm(o[:, None] - np.stack(
                [top[:-1], bot[1:], bot[:-1], top[1:]], 1), axis=2))
        return (reach[0] - reach[1]).ravel()

    def residual(self, x, regularise=1e-3):
        top0, top1, bottom = self.unpack(x)
        rows = [self.rigidity(x)]
        gaps = np.diff(np.linalg.norm(top0 - self.s[0], axis=1))
        rows.append(10.0 * np.minimum(gaps - self.min_pitch, 0.0))
        for top, bot, u in ((top0, bottom[0], self.u0), (top1, bottom[1], self.u1)):
            _, f1, f2 = pivots(top, bot)
            for f in (f1, f2):
                rows += [HINGE * np.minimum(f - FRACTION, 0),
                         HINGE * np.minimum(1 - FRACTION - f, 0)]
            line = bot - top
            length = np.linalg.norm(line, axis=1)
            rows += [regularise * (length - u), 10.0 * np.minimum(length - self.min_line, 0.0),
                     regularise * cross2(normals(top), line)]
            if self.weight:
                for p, q in ((top[:-1], bot[1:]), (bot[:-1], top[1:])):
                    for k in range(1, REACH + 1):
                        d = segment_distance(p[:-k], q[:-k], p[k:], q[k:])
                        rows.append(self.weight * np.minimum(d - self.separation, 0.0))
        return np.concatenate(rows)

    def structure(self, x, source_curve, target_curve) -> tuple:
        top0, top1, bottom = self.unpack(x)

        def pins(top, bot):
            """(U, 2, 3, 2): A1 from the top pin to the next bottom one, A2 the other way."""
            o = pivots(top, bot)[0]
            return np.stack([np.stack([top[:-1], o, bot[1:]], 1),
                             np.stack([bot[:-1], o, top[1:]], 1)], 1)

        p0, p1 = pins(top0, bottom[0]), pins(top1, bottom[1])
        s = assemble(list(p0[:, None]), closed=False, anchor_t1=p1[0, :, 0],
                     source=source_curve, target=target_curve)
        return s, p1.reshape(-1, 3, 2)


def solve(chain: Chain, *, weights=(0.0,), say=None) -> np.ndarray:
    """The chain's unknowns after one solve per separation weight, from its start."""
    x = chain.start()
    for weight in weights:
        chain.weight = weight
        x = least_squares(chain.residual, x, x_scale="jac",
                          max_nfev=300 if weight else 5000).x
        if say is not None:
            say(f"separation weight {weight:g}: rigidity misfit "
                f"{np.abs(chain.rigidity(x)).max():.3g} mm")
    return x


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--design", default=str(DESIGN))
    ap.add_argument("--per", type=int, default=2, help="units per target edge")
    ap.add_argument("--u0", type=float, default=100.0)
    ap.add_argument("--u1", type=float, default=35.0)
    ap.add_argument("--min-line", type=float, default=26.0)
    ap.add_argument("--min-pitch", type=float, default=25.0)
    ap.add_argument("--separation", type=float, default=0.0,
                    help="same-layer centre-line distance to ask for (mm); 0: none")
    args = ap.parse_args(argv)
    d = read_design(args.design)
    chain = Chain(d.source.points, d.target.points, args.per, u0=args.u0, u1=args.u1,
                  min_line=args.min_line, min_pitch=args.min_pitch,
                  separation=args.separation)
    x = solve(chain, weights=(0.0, 0.1, 1.0, 10.0) if args.separation else (0.0,),
              say=print)
    structure, p1 = chain.structure(x, d.source, d.target)
    dep = simulate(structure, samples=201)
    print(f"{structure.n_units} units; deploys: {dep.message}")
    if dep.success:
        pins = deployed_pins(structure.pins, dep.angles, dep.offsets)
        near = SameLayerPairs(structure.topology).approach(pins, 40.0)
        print(f"t = 1 pins from the solved state: {np.abs(pins[-1] - p1).max():.3g} mm; "
              f"closest same-layer centre lines over the deployment: {near.dist.min():.3g} mm")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
