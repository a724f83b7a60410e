"""TR: jamflow's run files read back by the tools physicists use (OVITO, ASE, pandas, numpy,
signac), compared with what jamflow knows (`expected.json`, written by round_trip.rs).

    python round_trip.py expected.json rows.json

Writes one row per check: case, quantity, tool value, jamflow value, difference and the name
of its tolerance (the numbers and the reasons are in round_trip.rs). Every difference is a
maximum over discs, frames or fields, or a count of mismatches. Rows with `expect_fail` come
from the self-check: the same checks against wrong expectations, which must fail.
"""

import csv
import glob
import json
import os
import sys

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import signac  # noqa: E402
import ase.io  # noqa: E402
from ovito.io import import_file  # noqa: E402

rows = []


def num(x):
    """A float for JSON: None for NaN (JSON has no NaN)."""
    x = float(x)
    return None if np.isnan(x) else x


def row(case, quantity, tool, jamflow, difference, tol):
    rows.append(
        dict(
            case=case,
            quantity=quantity,
            tool=num(tool),
            jamflow=num(jamflow),
            difference=num(difference),
            tol=tol,
        )
    )


def count(case, quantity, tool, jamflow):
    row(case, quantity, tool, jamflow, abs(tool - jamflow), "exact")


def min_image(d, lx, ly, xy):
    """Separations d (N x 2) brought to their minimum image in the box (lx, ly, xy)."""
    d = np.array(d, dtype=float)
    ny = np.round(d[:, 1] / ly)
    d[:, 0] -= ny * xy
    d[:, 1] -= ny * ly
    d[:, 0] -= np.round(d[:, 0] / lx) * lx
    return d


def ovito_cell(data):
    """(lx, ly, xy, origin x, origin y) of an OVITO cell: columns a, b, c, origin."""
    c = np.array(data.cell[...])
    return c[0, 0], c[1, 1], c[0, 1], c[0, 3], c[1, 3], c[1, 0]


def by_id(ids, *arrays):
    order = np.argsort(ids)
    return [np.asarray(a)[order] for a in arrays]


def check_data_ovito(case, path, want):
    """A LAMMPS data file through OVITO: count, ids, types, cell, positions."""
    d = import_file(path).compute()
    p = d.particles
    ids, types, pos = by_id(
        np.array(p["Particle Identifier"]),
        np.array(p["Particle Identifier"]),
        np.array(p["Particle Type"]),
        np.array(p["Position"])[:, :2],
    )
    check_structure(case + " (OVITO)", path, want, ids, types, pos, ovito_cell(d))


def check_data_ase(case, path, want):
    """An atomic LAMMPS data file through ASE: count, ids, types, cell, positions."""
    a = ase.io.read(path, format="lammps-data", atom_style="atomic")
    ids, types, pos = by_id(
        a.arrays["id"], a.arrays["id"], a.arrays["type"], a.positions[:, :2]
    )
    c = np.array(a.cell[:])  # rows a, b, c; ASE puts the origin at 0
    check_structure(
        case + " (ASE)", path, want, ids, types, pos, (c[0, 0], c[1, 1], c[1, 0], 0.0, 0.0, c[0, 1])
    )


def check_structure(case, path, want, ids, types, pos, cell):
    lx, ly, xy, ox, oy, ax_y = cell
    n = len(want["types"])
    name = os.path.basename(path)
    count(case, f"{name}: disc count", len(ids), n)
    count(case, f"{name}: ids other than 1..N", int(np.sum(ids != np.arange(1, len(ids) + 1))), 0)
    if len(ids) != n:
        return
    count(case, f"{name}: types differing", int(np.sum(types != np.array(want["types"]))), 0)
    wl = want["cell"]
    cell_diff = max(abs(lx - wl[0]), abs(ly - wl[1]), abs(xy - wl[2]), abs(ox), abs(oy), abs(ax_y))
    row(case, f"{name}: cell lx, ly, xy, origin (max abs, d)", xy, wl[2], cell_diff, "length")
    d = np.abs(pos - np.array([ox, oy]) - np.array(want["pos"]))
    row(case, f"{name}: positions (max abs, d)", np.nan, np.nan, d.max(), "length")


def check_trajectory(run, want):
    """trajectory.lammpstrj through OVITO: frames, ids, types, radii, the cell of every frame
    (across the flip) and positions against the snapshots (numpy), modulo the lattice."""
    case = "AQS trajectory.lammpstrj (OVITO)"
    pipe = import_file(os.path.join(run, "trajectory.lammpstrj"), multiple_frames=True)
    frames = want["frames"]
    count(case, "frames", pipe.source.num_frames, len(frames))
    n = want["n"]
    worst = dict(count=0, ids=0, types=0, radius=0.0, cell=0.0, pos=0.0, step=0)
    tilts = []
    for k, (step, lx, ly, xy, _flips) in enumerate(frames[: pipe.source.num_frames]):
        d = pipe.compute(k)
        p = d.particles
        worst["step"] += int(d.attributes["Timestep"] != step)
        worst["count"] += int(p.count != n)
        if p.count != n:
            continue
        pid = np.array(p["Particle Identifier"])
        ids, types, rad, pos = by_id(
            pid, pid, np.array(p["Particle Type"]), np.array(p["Radius"]), np.array(p["Position"])[:, :2]
        )
        worst["ids"] += int(np.sum(ids != np.arange(1, n + 1)))
        worst["types"] += int(np.sum(types != np.array(want["types"])))
        worst["radius"] = max(worst["radius"], np.abs(rad - np.array(want["radius"])).max())
        olx, oly, oxy, ox, oy, ax_y = ovito_cell(d)
        tilts.append(oxy / oly)
        worst["cell"] = max(
            worst["cell"], abs(olx - lx), abs(oly - ly), abs(oxy - xy), abs(ox), abs(oy), abs(ax_y)
        )
        snap = np.load(os.path.join(run, "snapshots", f"pos_{step:08d}.npy"))
        sep = min_image(pos - np.array([ox, oy]) - snap, lx, ly, xy)
        worst["pos"] = max(worst["pos"], np.abs(sep).max())
    count(case, "frames whose timestep differs from its step", worst["step"], 0)
    count(case, "frames with a disc count other than N", worst["count"], 0)
    count(case, "ids other than 1..N (all frames)", worst["ids"], 0)
    count(case, "types differing (all frames)", worst["types"], 0)
    row(case, "radii, single precision in OVITO (max abs, d)", np.nan, np.nan, worst["radius"], "radius")
    row(case, "cell lx, ly, xy, origin of every frame (max abs, d)", np.nan, np.nan, worst["cell"], "length")
    # the flip: the tilt strain jumps by -1 once the cumulative strain passes 1/2
    jumps = int(np.sum(np.diff(tilts) < -0.5))
    count(case, "box flips seen by OVITO", jumps, want["flips"])
    row(case, "positions against snapshots/*.npy, modulo the lattice (max abs, d)", np.nan, np.nan, worst["pos"], "length")


def d2min_numpy(before, after, lat0, lat1, cutoff):
    """Falk-Langer D2min (round_trip.rs names the definition), O(N^2) in numpy."""
    lx, ly, s0 = lat0
    s1 = lat1[2]
    d = before[None, :, :] - before[:, None, :]  # d[i, j] = r_j - r_i
    ny = np.round(d[..., 1] / ly)
    dx = d[..., 0] - ny * s0 * ly
    mx = np.round(dx / lx)
    d0 = d - np.stack([mx * lx + ny * s0 * ly, ny * ly], axis=-1)
    d1 = after[None, :, :] - after[:, None, :] - np.stack([mx * lx + ny * s1 * ly, ny * ly], axis=-1)
    w = d1 - d0
    near = (np.sum(d0 * d0, axis=-1) < cutoff * cutoff) & ~np.eye(len(before), dtype=bool)
    out = np.zeros(len(before))
    for i in range(len(before)):
        a, b = d0[i][near[i]], w[i][near[i]]
        if len(a) < 2:
            continue
        y = a.T @ a
        det = np.linalg.det(y)
        if det <= 1e-12 * np.trace(y) ** 2:
            continue
        e = (b.T @ a) @ np.linalg.inv(y)
        out[i] = np.sum((b - a @ e.T) ** 2)
    return out


def check_event_dump(run, want):
    """events.lammpstrj through OVITO: one frame per row of events.csv, and its ux uy u d2min
    against a recomputation from the snapshots before and after the event (numpy)."""
    case = "AQS events.lammpstrj (OVITO)"
    steps = pd.read_csv(os.path.join(run, "events.csv"))["step"].to_numpy()
    pipe = import_file(os.path.join(run, "events.lammpstrj"), multiple_frames=True)
    count(case, "frames (rows of events.csv)", pipe.source.num_frames, len(steps))
    dg = want["dgamma"]
    lx, ly = want["frames"][0][1], want["frames"][0][2]
    shear = {f[0]: f[3] / ly + f[4] for f in want["frames"]}  # total box strain per step
    bad_step, du, dd, dmax = 0, 0.0, 0.0, 0.0
    for k, step in enumerate(steps[: pipe.source.num_frames]):
        d = pipe.compute(k)
        bad_step += int(d.attributes["Timestep"] != step)
        p = d.particles
        pid = np.array(p["Particle Identifier"])
        ux, uy, u, d2 = by_id(pid, *(np.array(p[c]) for c in ["ux", "uy", "u", "d2min"]))
        before = np.load(os.path.join(run, "snapshots", f"pos_{step - 1:08d}.npy"))
        after = np.load(os.path.join(run, "snapshots", f"pos_{step:08d}.npy"))
        wx = after[:, 0] - before[:, 0] - dg * before[:, 1]
        wy = after[:, 1] - before[:, 1]
        du = max(du, np.abs(ux - wx).max(), np.abs(uy - wy).max(), np.abs(u - np.hypot(wx, wy)).max())
        s1 = shear[int(step)]
        ref = d2min_numpy(before, after, (lx, ly, s1 - dg), (lx, ly, s1), want["cutoff"])
        dd = max(dd, np.abs(d2 - ref).max())
        dmax = max(dmax, ref.max())
    count(case, "frames whose timestep is not the event's step", bad_step, 0)
    row(case, "ux, uy, u against the snapshots (max abs, d)", np.nan, np.nan, du, "length")
    row(case, "d2min against a numpy recomputation (max abs, d^2)", dmax, np.nan, dd, "d2min")


def check_tables(tables):
    """Every CSV of every run directory through pandas: the columns of src/run/columns.rs,
    numeric dtypes (text only in `file`), and the values against Python's exact float()."""
    for t in tables:
        run, schemas = t["dir"], t["schemas"]
        found = sorted(
            os.path.relpath(f, run) for f in glob.glob(os.path.join(run, "**", "*.csv"), recursive=True)
        )
        case = f"{t['case']} CSV tables (pandas)"
        extra, missing = sorted(set(found) - set(schemas)), sorted(set(schemas) - set(found))
        count(case, "tables without a schema in columns.rs" + "".join(" " + f for f in extra), len(extra), 0)
        count(case, "tables of columns.rs not written" + "".join(" " + f for f in missing), len(missing), 0)
        for name in found:
            if name not in schemas:
                continue
            path = os.path.join(run, name)
            df = pd.read_csv(path)
            cols = schemas[name]
            count(case, f"{name}: columns differing from columns.rs", sum(a != b for a, b in zip(df.columns, cols)) + abs(len(df.columns) - len(cols)), 0)
            with open(path, newline="") as fh:
                text = list(csv.reader(fh))[1:]
            count(case, f"{name}: rows", len(df), len(text))
            bad_dtype, worst = 0, 0.0
            for k, c in enumerate(df.columns):
                col = df[c]
                if c == "file":
                    bad_dtype += int(col.dtype.kind not in "OUT" and str(col.dtype) != "str")
                    continue
                bad_dtype += int(col.dtype.kind not in "iuf")
                if col.dtype.kind not in "iuf" or len(text) != len(df):
                    continue
                exact = np.array([float(r[k]) if r[k] != "" else np.nan for r in text])
                got = col.to_numpy(dtype=float)
                same_nan = np.isnan(exact) == np.isnan(got)
                bad_dtype += int(np.sum(~same_nan))
                ok = ~np.isnan(exact) & same_nan
                if ok.any():
                    rel = np.abs(got[ok] - exact[ok]) / np.maximum(np.abs(exact[ok]), 1e-300)
                    worst = max(worst, rel.max())
            count(case, f"{name}: columns not numeric, or with misread blanks", bad_dtype, 0)
            row(case, f"{name}: values against float() (max rel)", np.nan, np.nan, worst, "csv")


def check_npy(tables):
    """Every .npy through numpy: shape (N, 2), dtype float64, and one file per index row."""
    for t in tables:
        run, n = t["dir"], t["n"]
        case = f"{t['case']} snapshots (numpy)"
        files = sorted(glob.glob(os.path.join(run, "snapshots", "*.npy")))
        index = pd.read_csv(os.path.join(run, "snapshots", "index.csv"))
        count(case, "npy files (rows of snapshots/index.csv)", len(files), len(index))
        bad = 0
        for f in files:
            a = np.load(f)
            bad += int(a.shape != (n, 2) or a.dtype != np.float64 or not np.isfinite(a).all())
        count(case, f"files not ({n}, 2) float64 finite", bad, 0)
        missing = sum(not os.path.exists(os.path.join(run, "snapshots", f)) for f in index["file"])
        count(case, "index rows naming a missing file", missing, 0)


def check_signac(want):
    """The sweep workspace through signac: get_project opens it, its jobs are jamflow's, and
    signac's own id of each statepoint is the directory jamflow chose."""
    case = "sweep workspace (signac)"
    project = signac.get_project(want["ws"])
    project.check()  # raises on a corrupt workspace or a statepoint that does not hash to its id
    jobs = {j.id: j.statepoint() for j in project}
    expected = {j["id"]: j["statepoint"] for j in want["jobs"]}
    count(case, "jobs found", len(jobs), len(expected))
    count(case, "job ids not jamflow's", len(set(jobs) ^ set(expected)), 0)
    count(case, "statepoints differing", sum(jobs.get(i) != sp for i, sp in expected.items()), 0)
    ids = sum(project.open_job(sp).id != i for i, sp in expected.items())
    count(case, "signac's id of a statepoint is not its directory", ids, 0)
    count(case, "jobs in project.find_jobs({'seed': 1})", len(list(project.find_jobs({"seed": 1}))), sum(sp.get("seed") == 1 for sp in expected.values()))


def main():
    want = json.load(open(sys.argv[1]))
    aqs = want["aqs"]
    check_trajectory(aqs["dir"], aqs)
    check_event_dump(aqs["dir"], aqs)
    for case, d in want["data"]:
        for name, w in d["files"].items():
            path = os.path.join(d["dir"], name)
            check_data_ovito(case, path, w)
            if d["atomic"]:
                check_data_ase(case, path, w)
    check_tables(want["tables"])
    check_npy(want["tables"])
    check_signac(want["signac"])
    self_check(want)
    json.dump(rows, open(sys.argv[2], "w"), indent=1)


def self_check(want):
    """The same checks against deliberately wrong expectations: the rows they target must
    fail (the tier can fail). A tilt of the wrong sign, a misnamed column, swapped types."""
    global rows
    kept, rows = rows, []
    aqs = want["aqs"]
    check_trajectory(aqs["dir"], dict(aqs, frames=[[s, lx, ly, -xy, f] for s, lx, ly, xy, f in aqs["frames"]]))
    t = want["tables"][0]
    obs = t["schemas"]["observables.csv"]
    check_tables([dict(t, schemas=dict(t["schemas"], **{"observables.csv": ["stepp"] + obs[1:]}))])
    d = want["data"][0][1]
    w = d["files"]["final.data"]
    check_data_ase("AQS", os.path.join(d["dir"], "final.data"), dict(w, types=[3 - k for k in w["types"]]))
    targets = [
        "cell lx, ly, xy, origin of every frame",
        "positions against snapshots",
        "observables.csv: columns differing",
        "final.data: types differing",
    ]
    wrong = [r for r in rows if any(q in r["quantity"] for q in targets)]
    rows = kept
    for r in wrong:
        r["case"] = "self-check: " + r["case"]
        r["expect_fail"] = True
    assert len(wrong) == len(targets), [r["quantity"] for r in wrong]
    rows += wrong


main()
