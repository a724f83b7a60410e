#!/usr/bin/env python3
"""LAMMPS reference driver for jamflow.

LAMMPS does the physics: every subcommand (except random-data) runs one deck
of ../lammps-inputs/ through the LAMMPS Python module and writes what the deck
computed as JSON or CSV.  See ../lammps-inputs/README.md and README.md here.

Run it with the project venv (which has `lammps[mpi]` and numpy):

    .venv/bin/python reference/lammps_driver.py eval --data init.data --out eval.json
    .venv/bin/python reference/lammps_driver.py minimize --data init.data --style cg --out min.json
    .venv/bin/python reference/lammps_driver.py aqs --data init.data --steps 300 --out aqs.csv
    .venv/bin/python reference/lammps_driver.py aqs --data chunk1.data --steps 500 --first-step 500 --out chunk2.csv
    .venv/bin/python reference/lammps_driver.py rattlers --data min.data --out rattlers.json
    .venv/bin/python reference/lammps_driver.py md --data initial.data --V 0.0528 --dt 0.0314 --steps 1000 --out md.csv
    .venv/bin/python reference/lammps_driver.py random-data --n 64 --phi 0.9 --seed 1 --out r.data
"""

from __future__ import annotations

import argparse
import ctypes
import json
import math
import os
import shutil
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
DECKDIR = os.path.normpath(os.path.join(HERE, "..", "lammps-inputs"))
VENV = os.path.normpath(os.path.join(HERE, "..", ".venv"))

RADIUS = {1: 0.5, 2: 0.7}  # type -> disc radius (see lammps-inputs/common.in)

_MONTHS = ["Jan", "Feb", "Mar", "Apr", "May", "Jun",
           "Jul", "Aug", "Sep", "Oct", "Nov", "Dec"]


# --------------------------------------------------------------------------
# LAMMPS plumbing
# --------------------------------------------------------------------------

def _import_lammps():
    """Import the lammps module; preload the venv's libmpi.so.12 first.

    The pip wheel's liblammps.so needs libmpi.so.12, which lives in VENV/lib
    and is not on the loader path unless LD_LIBRARY_PATH says so.  Loading it
    RTLD_GLOBAL beforehand makes the import work without the env var.
    """
    for prefix in (sys.prefix, VENV):
        lib = os.path.join(prefix, "lib", "libmpi.so.12")
        if os.path.exists(lib):
            ctypes.CDLL(lib, mode=ctypes.RTLD_GLOBAL)
            break
    import lammps  # noqa: E402
    return lammps


def _version_info(L) -> dict:
    v = int(L.version())  # e.g. 20250722
    y, m, d = v // 10000, (v // 100) % 100, v % 100
    info = {"lammps_version": f"{d} {_MONTHS[m - 1]} {y}", "lammps_version_int": v}
    try:
        from importlib.metadata import version
        info["lammps_python_package"] = version("lammps")  # e.g. 2025.7.22.4.0
    except Exception:  # pragma: no cover - metadata missing
        pass
    return info


class Deck:
    """One LAMMPS instance running one deck with -var settings."""

    def __init__(self, deck: str, variables: dict, lammps_log: str | None = None):
        self.deck = deck
        # str() of a Python float is its shortest round-trip repr
        self.variables = {k: str(v) for k, v in variables.items() if v is not None}
        self.tmp = tempfile.mkdtemp(prefix="jamflow-lammps-")
        self.variables.setdefault("deckdir", DECKDIR)
        self.variables.setdefault("minlog", os.path.join(self.tmp, "min_stats.log"))
        self.variables.setdefault("mainlog", lammps_log if lammps_log else "none")
        args = ["-nocite", "-screen", "none", "-log", lammps_log if lammps_log else "none"]
        for k, v in self.variables.items():
            args += ["-var", k, v]
        lammps = _import_lammps()
        self.lammps = lammps
        self.L = lammps.lammps(cmdargs=args)

    def run(self):
        try:
            self.L.file(os.path.join(DECKDIR, self.deck))
        except Exception as exc:  # LAMMPS raises plain Exception with its ERROR text
            self.close()
            raise SystemExit(f"LAMMPS failed in {self.deck}: {exc}") from exc
        return self

    # -- reading results ---------------------------------------------------
    def thermo(self, name: str) -> float:
        return float(self.L.get_thermo(name))

    def pressure(self) -> dict:
        """Full-precision values of compute p (virial-only pressure)."""
        C = self.lammps
        press = self.L.extract_compute("p", C.LMP_STYLE_GLOBAL, C.LMP_TYPE_SCALAR)
        vec = self.L.extract_compute("p", C.LMP_STYLE_GLOBAL, C.LMP_TYPE_VECTOR)
        pxx, pyy, pxy = float(vec[0]), float(vec[1]), float(vec[3])
        return {"press": float(press), "pxx": pxx, "pyy": pyy, "pxy": pxy,
                "shear_stress": 0.0 - pxy}

    def box(self) -> dict:
        boxlo, boxhi, xy, yz, xz, _periodicity, _changed = self.L.extract_box()
        lx, ly = boxhi[0] - boxlo[0], boxhi[1] - boxlo[1]
        return {"xlo": boxlo[0], "ylo": boxlo[1], "lx": lx, "ly": ly, "xy": xy,
                "area": lx * ly, "tilt_strain": xy / ly}

    def per_atom(self, *names) -> list:
        """Rows [id, *values] sorted by atom id, local atoms only (no ghosts).

        names: x y (positions as LAMMPS holds them, i.e. wrapped into the
        box), fx fy (forces), ix iy (image flags), type.
        """
        nlocal = int(self.L.extract_global("nlocal"))
        get = self.L.numpy.extract_atom
        ids = get("id")[:nlocal].astype(int)
        cols = []
        for name in names:
            if name in ("x", "y"):
                cols.append([float(v) for v in get("x")[:nlocal, "xy".index(name)]])
            elif name in ("fx", "fy"):
                cols.append([float(v) for v in get("f")[:nlocal, ("fx", "fy").index(name)]])
            elif name in ("ix", "iy"):
                # imageint is 32 bit (LAMMPS_SMALLBIG): 10 bits per dim, offset 512
                img = get("image")[:nlocal].astype("int64")
                comp = ("ix", "iy").index(name)
                cols.append([int(v) for v in ((img >> (10 * comp)) & 1023) - 512])
            elif name == "type":
                cols.append([int(v) for v in get("type")[:nlocal]])
            else:
                raise KeyError(name)
        rows = [[int(ids[k])] + [c[k] for c in cols] for k in range(nlocal)]
        rows.sort(key=lambda r: r[0])
        return rows

    def var(self, name: str):
        return self.L.extract_variable(name)

    def min_stats(self) -> dict:
        """Minimizer statistics read back by minstats.in from the LAMMPS log."""
        stop = self.L.extract_variable("min_stop", None, self.lammps.LMP_VAR_STRING)
        return {"iterations": int(round(self.L.extract_variable("min_niter"))),
                "force_evals": int(round(self.L.extract_variable("min_neval"))),
                "stop_criterion": stop}

    def close(self):
        try:
            self.L.close()
        finally:
            shutil.rmtree(self.tmp, ignore_errors=True)


def _write_json(path: str, obj: dict):
    # one top-level key per line, values compact (rows of per-atom lists stay
    # one line each); floats are repr()ed by json, so they round-trip exactly
    lines = []
    for k, v in obj.items():
        if isinstance(v, list) and v and isinstance(v[0], list):
            inner = ",\n  ".join(json.dumps(r) for r in v)
            lines.append(f" {json.dumps(k)}: [\n  {inner}\n ]")
        else:
            lines.append(f" {json.dumps(k)}: {json.dumps(v)}")
    text = "{\n" + ",\n".join(lines) + "\n}"
    if path == "-":
        sys.stdout.write(text + "\n")
    else:
        with open(path, "w") as fh:
            fh.write(text + "\n")


def _header(D: Deck, deck: str, parameters: dict) -> dict:
    out = _version_info(D.L)
    out["deck"] = deck
    out["parameters"] = parameters
    out["natoms"] = int(D.L.get_natoms())
    return out


# --------------------------------------------------------------------------
# subcommands
# --------------------------------------------------------------------------

def cmd_eval(a):
    params = {"data": os.path.abspath(a.data)}
    v = {"data": params["data"]}
    if a.pair_deck:  # another pair style than common.in's harmonic/cut (e.g. hertzian.in)
        params.update(pair_deck=a.pair_deck, k=a.k)
        v.update(pair_deck=a.pair_deck, k=a.k)
    D = Deck("eval.in", v, a.lammps_log).run()
    try:
        out = _header(D, "eval.in", params)
        out["energy"] = D.thermo("pe")
        out.update(D.pressure())
        out["box"] = D.box()
        out["forces"] = D.per_atom("fx", "fy")
    finally:
        D.close()
    _write_json(a.out, out)


def cmd_born(a):
    params = {"data": os.path.abspath(a.data), "delta": a.delta}
    D = Deck("born.in", params, a.lammps_log).run()
    try:
        out = _header(D, "born.in", params)
        C = D.lammps
        out["area"] = D.box()["area"]
        out["pyy"] = D.pressure()["pyy"]
        for key, cid in (("c66", "born"), ("c66_numdiff", "bornfd")):
            vec = D.L.extract_compute(cid, C.LMP_STYLE_GLOBAL, C.LMP_TYPE_VECTOR)
            out[key] = float(vec[5])  # Voigt 66 = xy-xy, energy units
    finally:
        D.close()
    _write_json(a.out, out)


def _min_vars(a) -> dict:
    return {"style": a.style, "ftol": a.ftol, "maxiter": a.maxiter,
            "maxeval": a.maxeval, "dt": a.dt, "line": a.line}


def cmd_minimize(a):
    params = {"data": os.path.abspath(a.data), **_min_vars(a)}
    v = dict(params)
    if a.write_data:
        v["write_data"] = os.path.abspath(a.write_data)
        params["write_data"] = v["write_data"]
    D = Deck("minimize.in", v, a.lammps_log).run()
    try:
        out = _header(D, "minimize.in", params)
        out["energy"] = D.thermo("pe")
        out.update(D.pressure())
        out.update(D.min_stats())
        out["fnorm"] = D.thermo("fnorm")
        out["fmax"] = D.thermo("fmax")
        out["box"] = D.box()
        out["positions"] = D.per_atom("x", "y")
        out["images"] = D.per_atom("ix", "iy")
        out["types"] = D.per_atom("type")
    finally:
        D.close()
    _write_json(a.out, out)


AQS_COLUMNS = ("step,strain,energy,pressure,shear_stress,pxx,pyy,iterations,force_evals,"
               "fnorm,pxy,xy,stop,contacts,z,z_nr,rattlers")  # header written by aqs.in


def cmd_aqs(a):
    if a.steps < 0:
        raise SystemExit("--steps must be >= 0")
    if a.first_step < 0:
        raise SystemExit("--first-step must be >= 0")
    if a.maxiter < 1:
        # aqs.in would `quit 1`: the rattler count is cached per timestep, so
        # every minimization must advance the timestep
        raise SystemExit("aqs needs --maxiter >= 1")
    params = {"data": os.path.abspath(a.data), "steps": a.steps, "dgamma": a.dgamma,
              "first_step": a.first_step, **_min_vars(a)}
    v = dict(params)
    out_csv = os.path.abspath(a.out)
    v["out"] = out_csv
    if a.write_data:
        v["write_data"] = os.path.abspath(a.write_data)
        params["write_data"] = v["write_data"]
    D = Deck("aqs.in", v, a.lammps_log).run()
    try:
        meta = _header(D, "aqs.in", params)
        meta["csv"] = out_csv
        meta["csv_columns"] = AQS_COLUMNS.split(",")
        meta["final_box"] = D.box()
    finally:
        D.close()
    if a.meta:
        _write_json(a.meta, meta)


MD_COLUMNS = ("step,time,shear_stress_wall,shear_stress_bottom,normal_stress_wall,"
              "shear_stress_virial,pressure,kinetic_energy")


def cmd_md(a):
    """Walled dissipative MD (md.in) from a jamflow MD data file.

    Writes a CSV of interval means (the columns of jamflow's observables.csv that LAMMPS
    computes, same definitions), a profile CSV (step,bin,y,vx,samples) and optionally the
    final id,xu,yu,vx,vy.  '#' header lines carry the LAMMPS version, deck, parameters and
    the note (the tolerance the file is checked with).
    """
    if a.steps < 0 or a.every < 1 or a.steps % a.every:
        raise SystemExit("--steps must be a non-negative multiple of --every >= 1")
    params = {"data": os.path.abspath(a.data), "V": a.V, "dt": a.dt, "steps": a.steps,
              "damping": a.damping, "mass": a.mass, "every": a.every, "bins": a.bins,
              "ylo": a.ylo, "yhi": a.yhi, "gap": a.yhi - a.ylo}
    v = {k: params[k] for k in ("data", "V", "dt", "damping", "mass", "every", "bins",
                                "ylo", "yhi")}
    D = Deck("md.in", v, a.lammps_log).run()
    C = D.lammps
    L = D.L
    try:
        meta = _header(D, "md.in", params)
        lx = D.box()["lx"]
        area = lx * (a.yhi - a.ylo)
        rows, prof = [], []
        for k in range(a.steps // a.every):
            L.command(f"run {a.every}" + (" pre no post no" if k else ""))
            step = (k + 1) * a.every
            f = [L.extract_fix("avt", C.LMP_STYLE_GLOBAL, C.LMP_TYPE_VECTOR, i) for i in range(7)]
            ke = L.extract_compute("ke", C.LMP_STYLE_GLOBAL, C.LMP_TYPE_SCALAR)
            # stress/atom sums are -(virial): sigma = -W_xy / A = sum S_xy / A
            rows.append([step, step * a.dt, -f[0] / lx, f[2] / lx, f[1] / lx,
                         f[6] / area, -(f[4] + f[5]) / (2 * area), ke])
            for b in range(a.bins):
                # columns: Coord1, Ncount (mean per step), vx
                y = L.extract_fix("avp", C.LMP_STYLE_GLOBAL, C.LMP_TYPE_ARRAY, b, 0)
                n = L.extract_fix("avp", C.LMP_STYLE_GLOBAL, C.LMP_TYPE_ARRAY, b, 1)
                vx = L.extract_fix("avp", C.LMP_STYLE_GLOBAL, C.LMP_TYPE_ARRAY, b, 2)
                prof.append([step, b, y, vx, n * a.every])
        final = None
        if a.final:
            nlocal = int(L.extract_global("nlocal"))
            get = L.numpy.extract_atom
            ids = get("id")[:nlocal].astype(int)
            x, vel, img = get("x"), get("v"), get("image")[:nlocal].astype("int64")
            ix = ((img & 1023) - 512)
            final = sorted([int(ids[i]), float(x[i, 0] + ix[i] * lx), float(x[i, 1]),
                            float(vel[i, 0]), float(vel[i, 1])] for i in range(nlocal))
    finally:
        D.close()
    head = [f"# lammps_version: {meta['lammps_version']} ({meta.get('lammps_python_package', '')})",
            "# deck: lammps-inputs/md.in (pair granular hooke 2.0 b damping velocity)",
            "# parameters: " + json.dumps({**params, "data": os.path.basename(a.data)})]
    if a.note:
        head.append("# " + a.note)
    with open(a.out, "w") as fh:
        fh.write("\n".join(head) + "\n" + MD_COLUMNS + "\n")
        for r in rows:
            fh.write(",".join(repr(float(x)) if i else str(x) for i, x in enumerate(r)) + "\n")
    if a.profile:
        with open(a.profile, "w") as fh:
            fh.write("\n".join(head) + "\nstep,bin,y,vx,samples\n")
            for r in prof:
                fh.write(f"{r[0]},{r[1]},{r[2]!r},{r[3]!r},{r[4]!r}\n")
    if a.final:
        with open(a.final, "w") as fh:
            fh.write("id,x,y,vx,vy\n")
            for r in final:
                fh.write(f"{r[0]},{r[1]!r},{r[2]!r},{r[3]!r},{r[4]!r}\n")


def cmd_rattlers(a):
    params = {"data": os.path.abspath(a.data), "minimize": a.minimize, "zmin": a.zmin,
              "ntries": a.ntries}
    v = {"data": params["data"], "zmin": a.zmin}
    if a.ntries is not None:
        v["ntries"] = a.ntries
    if a.minimize:
        v.update({"minimize": a.minimize, "ftol": a.ftol, "maxiter": a.maxiter,
                  "maxeval": a.maxeval, "dt": a.dt, "line": a.line})
        params.update({k: v[k] for k in ("ftol", "maxiter", "maxeval", "dt", "line")})
    D = Deck("rattlers.in", v, a.lammps_log).run()
    try:
        out = _header(D, "rattlers.in", params)
        ntries = int(round(D.var("rattlers_ntries")))
        out["compute"] = f"compute rattlers all rattlers/atom type {a.zmin} {ntries}"
        out["compute_settings"] = {"cutoff": "type", "zmin": a.zmin, "ntries": ntries,
                                   "contact": "r < rc_ij (pair cutoff = R_i + R_j)"}
        C = D.lammps
        flags = D.L.numpy.extract_compute("rattlers", C.LMP_STYLE_ATOM, C.LMP_TYPE_VECTOR)
        nlocal = int(D.L.extract_global("nlocal"))
        ids = D.L.numpy.extract_atom("id")[:nlocal].astype(int)
        rattler_ids = sorted(int(i) for i, f in zip(ids, flags[:nlocal]) if f > 0.5)
        count = D.L.extract_compute("rattlers", C.LMP_STYLE_GLOBAL, C.LMP_TYPE_SCALAR)
        out["count"] = int(round(count))
        out["rattlers"] = rattler_ids
        if len(rattler_ids) != out["count"]:
            raise SystemExit("rattler flags and count disagree")
        out["energy"] = D.thermo("pe")
        out.update(D.pressure())
        if a.minimize:
            out.update(D.min_stats())
            out["fnorm"] = D.thermo("fnorm")
    finally:
        D.close()
    _write_json(a.out, out)


def random_data_text(n: int, phi: float, tilt: float, seed: int) -> str:
    """Random (overlapping) bidisperse configuration in a square box.

    n_large = n // 2 discs of radius 0.7 (type 2) and n - n_large of radius
    0.5 (type 1); L = sqrt(disc area / phi); tilt is the strain gamma, so
    xy = gamma * L.  Positions uniform in fractional coordinates of the
    tilted cell, i.e. wrapped inside it.  numpy default_rng(seed).
    """
    import numpy as np

    rng = np.random.default_rng(seed)
    n_large = n // 2
    n_small = n - n_large
    disc_area = math.pi * (n_small * RADIUS[1] ** 2 + n_large * RADIUS[2] ** 2)
    box = math.sqrt(disc_area / phi)
    xy = tilt * box
    types = np.array([1] * n_small + [2] * n_large)
    rng.shuffle(types)
    frac = rng.random((n, 2))
    x = frac[:, 0] * box + frac[:, 1] * xy
    y = frac[:, 1] * box
    lines = [f"LAMMPS data file written by jamflow lammps_driver.py random-data "
             f"(n={n} phi={phi!r} tilt={tilt!r} seed={seed})", "",
             f"{n} atoms", "2 atom types", "",
             f"0 {box!r} xlo xhi", f"0 {box!r} ylo yhi", "-0.5 0.5 zlo zhi",
             f"{xy!r} 0 0 xy xz yz", "", "Masses", "", "1 1", "2 1", "",
             "Atoms # atomic", ""]
    for i in range(n):
        lines.append(f"{i + 1} {int(types[i])} {float(x[i])!r} {float(y[i])!r} 0")
    return "\n".join(lines) + "\n"


def cmd_random_data(a):
    text = random_data_text(a.n, a.phi, a.tilt, a.seed)
    with open(a.out, "w") as fh:
        fh.write(text)


# --------------------------------------------------------------------------

def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)

    def common(sp, out_help):
        sp.add_argument("--data", required=True, help="LAMMPS data file (atom_style atomic)")
        sp.add_argument("--out", required=True, help=out_help)
        sp.add_argument("--lammps-log", default=None,
                        help="keep the LAMMPS log in this file (default: no log)")

    def minopts(sp, style=True):
        if style:
            sp.add_argument("--style", default="cg", help="min_style: cg (default) or fire")
        sp.add_argument("--ftol", type=float, default=1e-12, help="force two-norm tolerance")
        sp.add_argument("--maxiter", type=int, default=100000)
        sp.add_argument("--maxeval", type=int, default=1000000)
        sp.add_argument("--dt", type=float, default=0.005, help="timestep (fire)")
        sp.add_argument("--line", default="quadratic",
                        help="min_modify line: quadratic (LAMMPS default), backtrack, forcezero")

    sp = sub.add_parser("eval", help="energy, pressure tensor, forces (run 0)")
    common(sp, "output JSON ('-' = stdout)")
    sp.add_argument("--pair-deck", default=None,
                    help="deck replacing harmonic/cut, included by common.in (hertzian.in)")
    sp.add_argument("--k", type=float, default=1.0, help="prefactor k of --pair-deck")
    sp.set_defaults(func=cmd_eval)

    sp = sub.add_parser("born", help="Born term C66 of compute born/matrix, analytic and numdiff")
    common(sp, "output JSON ('-' = stdout)")
    sp.add_argument("--delta", type=float, default=1e-6, help="numdiff strain increment")
    sp.set_defaults(func=cmd_born)

    sp = sub.add_parser("minimize", help="minimize one configuration")
    common(sp, "output JSON ('-' = stdout)")
    minopts(sp)
    sp.add_argument("--write-data", default=None, help="write the minimized configuration here")
    sp.set_defaults(func=cmd_minimize)

    sp = sub.add_parser("aqs", help="athermal quasistatic shear; CSV written by aqs.in")
    common(sp, "output CSV")
    minopts(sp)
    sp.add_argument("--steps", type=int, required=True, help="strain steps after step 0")
    sp.add_argument("--dgamma", type=float, default=5e-5, help="strain increment per step")
    sp.add_argument("--first-step", type=int, default=0,
                    help="step number of the first row (chunked runs: rows K..K+S, "
                         "strain = step*dgamma; row K re-minimizes the input, drop it when stitching)")
    sp.add_argument("--write-data", default=None, help="write the final configuration here")
    sp.add_argument("--meta", default=None, help="also write a JSON with version/parameters")
    sp.set_defaults(func=cmd_aqs)

    sp = sub.add_parser("rattlers", help="rattlers by compute rattlers/atom")
    common(sp, "output JSON ('-' = stdout)")
    sp.add_argument("--minimize", default=None, choices=["cg", "fire"],
                    help="minimize with this min_style first (default: use the data as is)")
    sp.add_argument("--zmin", type=int, default=3, help="minimum contacts of a non-rattler")
    sp.add_argument("--ntries", type=int, default=None,
                    help="max removal rounds (default natoms+1: always converges)")
    minopts(sp, style=False)
    sp.set_defaults(func=cmd_rattlers)

    sp = sub.add_parser("md", help="walled dissipative MD (md.in); CSV of interval means")
    common(sp, "output CSV")
    sp.add_argument("--V", type=float, required=True, help="top-wall speed")
    sp.add_argument("--dt", type=float, required=True)
    sp.add_argument("--steps", type=int, required=True)
    sp.add_argument("--every", type=int, default=100, help="steps per output interval")
    sp.add_argument("--damping", type=float, default=1.0, help="b")
    sp.add_argument("--mass", type=float, default=1.0)
    sp.add_argument("--bins", type=int, default=24)
    sp.add_argument("--ylo", type=float, default=4.2, help="inner edge of the bottom wall")
    sp.add_argument("--yhi", type=float, default=57.0, help="inner edge of the top wall")
    sp.add_argument("--profile", default=None, help="also write the v_x(y) profile CSV")
    sp.add_argument("--final", default=None, help="also write final id,x,y,vx,vy")
    sp.add_argument("--note", default=None, help="a '#' line for the headers (tolerance)")
    sp.set_defaults(func=cmd_md)

    sp = sub.add_parser("random-data", help="random overlapping configuration (test data)")
    sp.add_argument("--n", type=int, required=True)
    sp.add_argument("--phi", type=float, required=True, help="packing fraction")
    sp.add_argument("--tilt", type=float, default=0.0, help="tilt strain gamma (xy = gamma*L)")
    sp.add_argument("--seed", type=int, default=0)
    sp.add_argument("--out", required=True)
    sp.set_defaults(func=cmd_random_data)

    a = p.parse_args(argv)
    a.func(a)


if __name__ == "__main__":
    main()
