"""Two campaigns side by side, paired run by run (``wbosc campaign compare A B``): the same spec
(seed, factors, runs) with different [params] or world overrides, e.g. two step strategies or
two controllers. Success rates with 95 % Wilson intervals, the discordant runs named, the exact
McNemar test on them, the same per 60° direction sector (with the smallest impulse that felled
each method there), and the medians of tilt and step count.

Runs are paired by index; a run is counted where both campaigns judged it (a success or a
failure; errors and diverged runs are left out and counted). Two folders whose factor values
differ at a run index are not paired: refused by name (exit 2)."""
from __future__ import annotations

import json
import math
import pathlib

from ..errors import InputError
from ..rundir import atomic_write_text
from .report import JUDGED, load, wilson

SECTOR_DEG = 60.0
KIND = "wbosc campaign comparison"


def mcnemar_exact(b: int, c: int) -> float:
    """Two-sided exact McNemar p-value for b and c discordant pairs (binomial, p = 1/2)."""
    n = b + c
    if n == 0:
        return 1.0
    k = min(b, c)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0 ** n
    return min(1.0, 2.0 * tail)


def _label(spec: dict, folder: pathlib.Path) -> str:
    params = spec.get("params", {})
    return ", ".join(f"{k}={v}" for k, v in params.items()) or folder.name


def _factor_columns(spec: dict) -> list[str]:
    return list(spec.get("factors", {}).keys())


def _rate(ok: int, n: int) -> dict:
    lo, hi = wilson(ok, n)
    return {"n": n, "successes": ok, "rate": ok / n if n else None, "wilson95": [lo, hi]}


def _median(values: list[float]):
    v = sorted(x for x in values if x is not None and math.isfinite(x))
    if not v:
        return None
    m = len(v) // 2
    return v[m] if len(v) % 2 else 0.5 * (v[m - 1] + v[m])


def _paired(ok: list[tuple[bool, bool]]) -> dict:
    """The two success rates of paired outcomes (a succeeded, b succeeded)."""
    return {"success": [_rate(sum(1 for x, _ in ok if x), len(ok)), _rate(sum(1 for _, y in ok if y), len(ok))]}


def compare(folder_a, folder_b) -> dict:
    """The paired comparison of two campaign folders (see the module docstring)."""
    fa, fb = pathlib.Path(folder_a), pathlib.Path(folder_b)
    spec_a, rows_a = load(fa)
    spec_b, rows_b = load(fb)
    ca, cb = spec_a["campaign"], spec_b["campaign"]
    for key in ("experiment", "seed"):
        if ca.get(key) != cb.get(key):
            raise InputError(f"'{fa}' and '{fb}' are not paired: campaign {key} {ca.get(key)!r} against {cb.get(key)!r}")
    if spec_a.get("factors") != spec_b.get("factors"):
        raise InputError(f"'{fa}' and '{fb}' are not paired: their [factors] differ")
    factors = _factor_columns(spec_a)
    by_a, by_b = {r["run"]: r for r in rows_a}, {r["run"]: r for r in rows_b}
    pairs, left_out = [], 0
    for i in sorted(set(by_a) & set(by_b)):
        ra, rb = by_a[i], by_b[i]
        for f in factors:
            if ra.get(f) != rb.get(f):
                raise InputError(f"'{fa}' and '{fb}' are not paired: run {i} has {f} = {ra.get(f)!r} against {rb.get(f)!r}")
        if ra.get("status") in JUDGED and rb.get("status") in JUDGED:
            pairs.append((ra, rb))
        else:
            left_out += 1
    if not pairs:
        raise InputError(f"'{fa}' and '{fb}' have no run that both judged")
    ok = [(ra["status"] == "success", rb["status"] == "success") for ra, rb in pairs]
    only_a = [ra["run"] for (ra, rb), (x, y) in zip(pairs, ok) if x and not y]
    only_b = [ra["run"] for (ra, rb), (x, y) in zip(pairs, ok) if y and not x]
    out = {
        "kind": KIND,
        "methods": [{"folder": str(fa), "label": _label(spec_a, fa), "campaign": ca.get("name")},
                    {"folder": str(fb), "label": _label(spec_b, fb), "campaign": cb.get("name")}],
        "variant": [ca.get("variant"), cb.get("variant")],
        "pairs": len(pairs),
        "left_out": left_out,
        **_paired(ok),
        "only_a_succeeded": only_a,
        "only_b_succeeded": only_b,
        "mcnemar_p": mcnemar_exact(len(only_a), len(only_b)),
        "median_max_tilt_rad": [_median([ra.get("max_orientation_error_rad") for ra, _ in pairs]),
                                _median([rb.get("max_orientation_error_rad") for _, rb in pairs])],
        "median_steps": [_median([ra.get("steps") for ra, _ in pairs]), _median([rb.get("steps") for _, rb in pairs])],
    }
    if "direction" in factors:
        sectors = []
        for k in range(int(360 / SECTOR_DEG)):
            lo, hi = k * SECTOR_DEG, (k + 1) * SECTOR_DEG
            idx = [j for j, (ra, _) in enumerate(pairs) if lo <= float(ra["direction"]) % 360.0 < hi]
            sub = [ok[j] for j in idx]
            entry = {"bin": [lo, hi], **_paired(sub),
                     "only_a_succeeded": sum(1 for x, y in sub if x and not y),
                     "only_b_succeeded": sum(1 for x, y in sub if y and not x)}
            entry["mcnemar_p"] = mcnemar_exact(entry["only_a_succeeded"], entry["only_b_succeeded"])
            if "impulse" in factors:
                for side, col in (("a", 0), ("b", 1)):
                    fell = [float(pairs[j][col]["impulse"]) for j in idx if not ok[j][col]]
                    entry[f"smallest_fall_{side}"] = min(fell) if fell else None
            sectors.append(entry)
        out["sectors"] = sectors
    return out


def _pct(r: dict) -> str:
    if r["rate"] is None:
        return "-"
    lo, hi = r["wilson95"]
    return f"{100 * r['rate']:.1f} % ({100 * lo:.1f}-{100 * hi:.1f})"


def markdown(c: dict) -> str:
    """The comparison as Markdown tables (what `wbosc campaign compare` prints)."""
    a, b = c["methods"][0]["label"], c["methods"][1]["label"]
    ra, rb = c["success"]
    lines = [f"{c['methods'][0]['campaign']} ({c['variant'][0]}), {c['pairs']} paired runs"
             + (f", {c['left_out']} left out (an error or diverged in either)" if c["left_out"] else ""),
             "",
             f"| | {a} | {b} |", "|---|---|---|",
             f"| success (95 % interval) | {_pct(ra)} | {_pct(rb)} |",
             f"| only this one succeeded | {len(c['only_a_succeeded'])} | {len(c['only_b_succeeded'])} |",
             f"| median max tilt (rad) | {_fmt(c['median_max_tilt_rad'][0])} | {_fmt(c['median_max_tilt_rad'][1])} |",
             f"| median steps | {_fmt(c['median_steps'][0])} | {_fmt(c['median_steps'][1])} |",
             "", f"exact McNemar p = {c['mcnemar_p']:.3g}; only {a}: runs {_runs(c['only_a_succeeded'])}; "
             f"only {b}: runs {_runs(c['only_b_succeeded'])}"]
    if "sectors" in c:
        has_fall = any("smallest_fall_a" in s for s in c["sectors"])
        head = f"| direction (°) | n | {a} | {b} | p |" + (" smallest fall (N s) |" if has_fall else "")
        lines += ["", head, "|---|---|---|---|---|" + ("---|" if has_fall else "")]
        for s in c["sectors"]:
            row = (f"| {s['bin'][0]:.0f}-{s['bin'][1]:.0f} | {s['success'][0]['n']} | {_pct(s['success'][0])} | "
                   f"{_pct(s['success'][1])} | "
                   f"{s['mcnemar_p']:.2g} |")
            if has_fall:
                row += f" {_fmt(s.get('smallest_fall_a'))} / {_fmt(s.get('smallest_fall_b'))} |"
            lines.append(row)
    return "\n".join(lines) + "\n"


def _fmt(x) -> str:
    if x is None:
        return "none"
    return f"{x:.3g}" if isinstance(x, float) else str(x)


def _runs(r: list) -> str:
    return ", ".join(map(str, r)) if r else "none"


def _ours(path: pathlib.Path) -> bool:
    try:
        return json.loads(path.read_text()).get("kind") == KIND
    except (OSError, ValueError, UnicodeDecodeError, AttributeError):
        return False


def main(folder_a, folder_b, json_path=None) -> str:
    """Compare, write the comparison to json_path (a new file, or one this command wrote: anything
    else is refused before any work), and return the Markdown."""
    if json_path:
        path = pathlib.Path(json_path)
        if path.is_dir():
            raise InputError(f"--json '{path}' is a folder: name a file")
        if path.exists() and not _ours(path):
            raise InputError(f"--json '{path}' exists and is not a comparison wbosc wrote: refusing to overwrite it")
        if not path.parent.is_dir():
            raise InputError(f"--json '{path}': the folder '{path.parent}' does not exist")
    c = compare(folder_a, folder_b)
    if json_path:
        from ..rundir import finite_json, writing

        with writing(path):
            atomic_write_text(path, json.dumps(finite_json(c), indent=2, allow_nan=False) + "\n")
    return markdown(c)
