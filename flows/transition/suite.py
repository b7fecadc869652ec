"""The Table 2 analogue: the transition flow and its two ablations on the built-in 12-pair suite.

    python -m flows.transition.suite [--pairs N] [--out DIR] [--no-write]
        [--suite NAME] [--variants full,...] [KEY=VALUE ...]

Pairs come from conf/suite/transition_pairs.yaml (`--suite transition_dev`: the 6 pairs that
choose the flow's tuned values, outside the reported suite; it prints only), read through importlib.resources
(flows.scenes.suite_entries), so the suite runs from an installed wheel too (6 same-style,
6 cross-style); structures are
assigned as in the seed (8 wing walls, 2 pony walls, 2 internal windows, by pair index). Every
variant of a pair shares the cache, so the ablations recompute only anchoring and below. Results
are pooled over all regions (2 per pair) and written to the `## Transition (Table 2 analogue)`
section of docs/results.md."""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import time

import numpy as np

STRUCTURES = ["wing_wall"] * 8 + ["pony_wall"] * 2 + ["internal_window"] * 2
VARIANTS = {"full": [], "w/o iterative": ["anchoring.iterative=false"],
            "w/o blending": ["anchoring.blending=false"]}
SUITE = "transition_pairs"  # the reported suite; --suite names another (printed, never written)
_REPO = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
# In a checkout the table goes to the repo's docs/; from an installed wheel, to ./docs/.
DOCS = os.path.join(_REPO if os.path.exists(os.path.join(_REPO, "pyproject.toml")) else os.getcwd(),
                    "docs", "results.md")
HEADING = "## Transition (Table 2 analogue)"


def load_pairs(suite: str = SUITE) -> list[dict]:
    """[{name, a, b}] in suite order: each side the suite's base settings with the pair's own."""
    from flows.scenes import suite_entries

    return [{"name": name, "a": entry["scenes"]["a"], "b": entry["scenes"]["b"]}
            for name, entry in suite_entries(suite).items()]


def overrides_for(pair: dict, structure: str) -> list[str]:
    out = [f"structure={structure}"]
    for side in ("a", "b"):
        for k, v in pair[side].items():
            out.append(f"scene_{side}.{k}={json.dumps(v).replace(' ', '')}")
    return out


def run_variant(overrides: list[str], out_dir: str):
    from hydra import compose, initialize_config_module

    from engine.runner import run_flow

    with initialize_config_module(config_module="conf", version_base="1.3"):
        cfg = compose("config", overrides=overrides)
    t0 = time.perf_counter()
    result = run_flow(cfg, out_dir)
    seconds = time.perf_counter() - t0
    with open(os.path.join(out_dir, "export", "localization.json")) as f:
        return result, json.load(f), seconds


def main(argv: list[str] | None = None) -> int:
    from engine.registry import registry

    ap = argparse.ArgumentParser(prog="python -m flows.transition.suite", description=__doc__)
    ap.add_argument("--pairs", type=int, default=12, help="first N pairs of the suite")
    ap.add_argument("--out", default="outputs/transition_suite", help="run directories")
    ap.add_argument("--cache", default=None, help="cache directory (default: the usual one)")
    ap.add_argument("--no-write", action="store_true", help="print only; leave docs/ alone")
    ap.add_argument("--suite", default=SUITE, help="pair suite conf/suite/NAME.yaml (another than "
                    f"{SUITE} is printed only)")
    ap.add_argument("--variants", default=",".join(VARIANTS),
                    help=f"comma-separated subset of: {', '.join(VARIANTS)}")
    ap.add_argument("overrides", nargs="*", help="config overrides for every run (KEY=VALUE); "
                    "printed only")
    opts = ap.parse_args(argv)
    variants = {v: VARIANTS[v] for v in opts.variants.split(",") if v in VARIANTS}
    if not variants or len(variants) != len(opts.variants.split(",")):
        raise SystemExit(f"error: --variants {opts.variants}: use a comma-separated subset of "
                         f"{', '.join(VARIANTS)}")
    registry().register_configs()
    pairs = load_pairs(opts.suite)[: opts.pairs]
    # a region that never localizes counts as 0 frames (not a failed run) so variants compare
    common = ["quiet=true", "record.enabled=false", "export.flythrough_frames=0",
              "anchoring.require_localized=false"]
    if opts.cache:
        common.append(f"cache_dir={opts.cache}")
    common += opts.overrides
    pooled = {v: {"rot": [], "trans": [], "psnr": [], "ssim": [], "pnp_inliers": [], "pnp_reproj": [],
                  "geo": [], "loc": 0, "left": 0, "videos": 0, "failed": [], "seconds": []} for v in variants}
    for i, pair in enumerate(pairs):
        structure = STRUCTURES[i % len(STRUCTURES)]
        for variant, extra in variants.items():
            tag = variant.replace("/", "").replace(" ", "_")
            out = os.path.join(opts.out, f"{i:02d}-{pair['name']}", tag)
            P = pooled[variant]
            try:
                res, anchoring, seconds = run_variant(overrides_for(pair, structure) + common + extra, out)
            except Exception as err:  # noqa: BLE001 - a failed pair is reported, not hidden
                P["failed"].append(f"{pair['name']}: {str(err).splitlines()[0][:160]}")
                print(f"[{i:02d} {pair['name']} {variant}] FAILED: {err}", flush=True)
                continue
            m = res["metrics"]
            P["seconds"].append(seconds)
            for r in anchoring.values():
                for lf in r["frames"]:
                    P["rot"].append(lf["rot_err_deg"])
                    P["trans"].append(lf["trans_err_m"])
                    P["pnp_inliers"].append(lf["inliers"])
                    P["pnp_reproj"].append(lf["reprojection_px"])
                P["loc"] += len(r["frames"])
                P["left"] += r["unlocalized"]
                P["videos"] += r["videos"]
            for region in ("LEFT", "RIGHT"):
                for k in ("psnr", "ssim"):
                    if f"{region}/{k}" in m:
                        P[k].append(m[f"{region}/{k}"])
                # seed-defined Inliers / Reproj (epipolar metric): (per-frame mean, frames,
                # per-inlier mean, inliers) so that they pool exactly over regions
                if f"{region}/geo_frames" in m:
                    P["geo"].append((m.get(f"{region}/inliers", 0.0), m[f"{region}/geo_frames"],
                                     m.get(f"{region}/reproj_px", 0.0), m.get(f"{region}/geo_inlier_total", 0.0)))
            nan = float("nan")
            print(f"[{i:02d} {pair['name']} {structure} {variant}] {seconds:.0f}s psnr={m.get('psnr', nan):.2f} "
                  f"rot={m.get('rot_err_med_deg', nan):.3f} trans={m.get('trans_err_med_m', nan):.4f} "
                  f"loc={m.get('localized_fraction', nan):.2f}", flush=True)
    text = table(pooled, len(pairs), opts)
    print(text)
    for variant, P in pooled.items():  # means too: a few large errors show there first
        print(f"{variant}: rot. err. mean {_f(P['rot'])} deg, trans. err. mean "
              f"{_f([t * 100 for t in P['trans']])} cm over {len(P['rot'])} frames")
    if not (opts.no_write or opts.overrides or opts.suite != SUITE or len(variants) < len(VARIANTS)):
        write_section(text)
    return 0


def _f(values, fn=np.mean, fmt="{:.3f}"):
    return fmt.format(fn(values)) if len(values) else "n/a"


def _pooled_geo(geo: list[tuple]) -> tuple[list[float], list[float]]:
    """([inliers per scored frame], [reprojection px per inlier]) pooled over regions, as lists
    of one value for `_f` (empty when nothing was scored)."""
    frames = sum(n for _, n, _, _ in geo)
    inliers = sum(k for _, _, _, k in geo)
    per_frame = [sum(v * n for v, n, _, _ in geo) / frames] if frames else []
    per_inlier = [sum(r * k for _, _, r, k in geo) / inliers] if inliers else []
    return per_frame, per_inlier


def table(pooled: dict, n_pairs: int, opts) -> str:
    cmd = "python -m flows.transition.suite" + (f" --pairs {opts.pairs}" if opts.pairs != 12 else "") + \
        (f" --suite {opts.suite}" if opts.suite != SUITE else "") + "".join(f" {o}" for o in opts.overrides)
    lines = [f"Command: `{cmd}` — {datetime.date.today().isoformat()}, {os.cpu_count()} cores, "
             f"{platform.machine()}; {n_pairs} pairs ({2 * n_pairs} regions), `blueprint` inpainter and "
             "video generator at their default inconsistency, `oracle` depth, `sift_pnp`.", "",
             "| variant | PSNR (T, held-out) | SSIM | LPIPS | Inliers | Reproj (px) | PnP inliers | "
             "PnP reproj (px) | rot. err. median (deg) | trans. err. median (cm) | localized | videos | "
             "failed runs | s / pair |",
             "|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for variant, P in pooled.items():
        frac = P["loc"] / max(1, P["loc"] + P["left"])
        geo_inliers, geo_reproj = _pooled_geo(P["geo"])
        lines.append(
            f"| {variant} | {_f(P['psnr'], fmt='{:.2f}')} | {_f(P['ssim'])} | unavailable (no local weights) | "
            f"{_f(geo_inliers, fmt='{:.1f}')} | {_f(geo_reproj)} | "
            f"{_f(P['pnp_inliers'], fmt='{:.0f}')} | {_f(P['pnp_reproj'])} | {_f(P['rot'], np.median)} | "
            f"{_f([t * 100 for t in P['trans']], np.median, '{:.2f}')} | {100 * frac:.1f}% ({P['loc']}) | "
            f"{P['videos']} | {len(P['failed'])} | {_f(P['seconds'], fmt='{:.0f}')} |")
    for variant, P in pooled.items():
        for f in P["failed"]:
            lines.append(f"\n- {variant} failed: {f}")
    return "\n".join(lines)


def write_section(text: str, path: str = DOCS) -> None:
    """Replace this section of docs/results.md (up to the next `## ` heading), keeping the rest."""
    path = os.path.abspath(path)
    doc = "# Results\n"
    if os.path.exists(path):
        with open(path) as f:
            doc = f.read()
    body = f"{HEADING}\n\n{text}\n"
    if HEADING in doc:
        head, rest = doc.split(HEADING, 1)
        nxt = rest.find("\n## ")
        tail = rest[nxt + 1:] if nxt >= 0 else ""
        doc = head + body + ("\n" + tail if tail else "")
    else:
        doc = doc.rstrip() + "\n\n" + body
    with open(path + ".tmp", "w") as f:
        f.write(doc)
    os.replace(path + ".tmp", path)


if __name__ == "__main__":
    raise SystemExit(main())
