"""Fits the contact observation model's load weights g and model error to the collisions
of one or more calibration runs (tools/calibrate_contact_cop.py JSON), and prints the CoP
error with the fitted g, with the model's default g and with equal shares (g = 0), overall
and by the number of touching pins, beside each run's averaging window and normal force.

    .venv/bin/python tools/fit_contact_cop.py docs/figures/contact_cop_calibration_point.json \
        docs/figures/contact_cop_calibration_hydroelastic.json [--json OUT.json]

The fit is least squares of measured minus predicted CoP over g (scipy's least_squares,
from g = 0); sigma_model_rms is the per-axis rms of the residual after it. Then, with that
g, the model error and the spread fraction are fitted by maximum likelihood of the
density PIM uses (cell/contact_observation.CopLogDensity: Gaussian of variance
model_error² + (spread_fraction · spread)², mixed with the 5 % uniform outlier; the
simulated sensor is noiseless, so no sensor term), and every run's collisions are scored
(mean log-density per collision, nats) under every run's fitted model and the defaults.
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares, minimize

from drake_insert.cell.components import tolerance_m
from drake_insert.cell.contact_observation import ContactModelConfig, CopLogDensity, PredictedCop, TouchingPins
from drake_insert.common.files import WriteAtomically
from drake_insert.scenario import LoadScenario


def _Collisions(path: str) -> tuple[dict, list[dict], np.ndarray, float, float]:
    with open(path) as f:
        run = json.load(f)
    scenario_path = Path(run["scenario"])
    if not scenario_path.exists():  # recorded in another checkout: this one's copy
        scenario_path = Path("scenarios") / scenario_path.name
    scenario = LoadScenario(str(scenario_path))
    rows = [r for r in run["collisions"] if "error_m" in r and not r["rejected"]]
    P = scenario.component.nominal_pin_xy_m()
    return run, rows, P, tolerance_m(scenario.component, scenario.board), _FootprintArea_m2(P, scenario.defects.rho_max_m)


def _Errors(
    rows: list[dict], P: np.ndarray, delta: float, g: np.ndarray | None, spreads: list | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(n, 2) measured minus predicted CoP (m) with load gradient g (None: equal shares), and
    (n,) the number of touching pins; the predictions' spreads (m) appended to `spreads`."""
    config = None if g is None else ContactModelConfig(load_gradient_per_m=[float(g[0]), float(g[1])])
    errors, counts = [], []
    for r in rows:
        d, e = np.asarray(r["pin_offsets_m"]), np.asarray(r["board_error_m"])
        touching = TouchingPins(d - e, np.asarray(r["xy_m"]), delta)
        predicted, spread = PredictedCop(P + d, touching, config)
        errors.append(np.asarray(r["cop_m"]) - predicted)
        counts.append(int(touching.sum()))
        if spreads is not None:
            spreads.append(float(spread))
    return np.array(errors), np.array(counts)


def _FootprintArea_m2(P: np.ndarray, rho_max_m: float) -> float:
    """As ContactPosterior.footprint_area_m2: the pins' reach plus 1 mm around."""
    return float(np.prod(np.ptp(P, axis=0) + 2.0 * rho_max_m + 2e-3))


def MeanLogDensity(rows, P, delta, area_m2, g, model_error_m, spread_fraction) -> float:
    """Mean log p(measured CoP) per collision (nats, CoP in m) under the model."""
    config = ContactModelConfig(
        load_gradient_per_m=[float(g[0]), float(g[1])], model_error_m=model_error_m, spread_fraction=spread_fraction
    )
    spreads: list[float] = []
    err, _ = _Errors(rows, P, delta, g, spreads)
    ll = CopLogDensity(err, np.full(len(err), model_error_m**2), np.zeros_like(err), np.array(spreads), config, area_m2)
    return float(np.mean(ll))


def _Stats(err_m: np.ndarray) -> dict:
    if len(err_m) == 0:
        return {"n": 0}
    e = err_m * 1e3
    radial = np.linalg.norm(e, axis=1)
    return {
        "n": len(e),
        "mean_x_mm": float(np.mean(e[:, 0])),
        "mean_y_mm": float(np.mean(e[:, 1])),
        "std_x_mm": float(np.std(e[:, 0])),
        "std_y_mm": float(np.std(e[:, 1])),
        "rms_x_mm": float(np.sqrt(np.mean(e[:, 0] ** 2))),
        "rms_y_mm": float(np.sqrt(np.mean(e[:, 1] ** 2))),
        "radial_median_mm": float(np.median(radial)),
        "radial_p90_mm": float(np.percentile(radial, 90)),
        "radial_max_mm": float(np.max(radial)),
    }


def _Table(err_m: np.ndarray, counts: np.ndarray) -> dict:
    out = {"all": _Stats(err_m)}
    for k in sorted(set(counts.tolist())):
        out[f"touching_{k}"] = _Stats(err_m[counts == k])
    return out


def Fit(path: str) -> dict:
    run, rows, P, delta, area = _Collisions(path)
    if not rows:
        raise SystemExit(f"error: '{path}': no accepted collision with a wrench")

    def residual(g):
        return _Errors(rows, P, delta, g)[0].reshape(-1) * 1e3

    fit = least_squares(residual, np.zeros(2), x_scale=1000.0)
    g = fit.x
    err_fit, counts = _Errors(rows, P, delta, g)
    err_default, _ = _Errors(rows, P, delta, np.asarray(ContactModelConfig().load_gradient_per_m))
    err_equal, _ = _Errors(rows, P, delta, None)

    def negative_log_likelihood(z):
        return -MeanLogDensity(rows, P, delta, area, g, float(np.exp(z[0])), float(np.exp(z[1])))

    ml = minimize(negative_log_likelihood, np.log([4e-4, 0.1]), method="Nelder-Mead", options={"xatol": 1e-3, "fatol": 1e-4})
    model_error_m, spread_fraction = (float(v) for v in np.exp(ml.x))
    samples = [r["samples"] for r in rows]
    durations = [r["duration_s"] for r in rows]
    forces = [r["normal_force_N"] for r in rows]
    return {
        "file": path,
        "scenario": run["scenario"],
        "collisions_accepted": len(rows),
        "samples_median": float(np.median(samples)),
        "window_median_s": float(np.median(durations)),
        "normal_force_median_N": float(np.median(forces)),
        "fitted_load_gradient_per_m": g.tolist(),
        "sigma_model_rms_mm": float(np.sqrt(np.mean(err_fit**2)) * 1e3),
        "ml_model_error_mm": model_error_m * 1e3,
        "ml_spread_fraction": spread_fraction,
        "with_fitted_g": _Table(err_fit, counts),
        "with_default_g": _Table(err_default, counts),
        "with_equal_shares": _Table(err_equal, counts),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", metavar="RUN.json")
    parser.add_argument("--json", metavar="OUT.json")
    args = parser.parse_args()
    fits = []
    for path in args.runs:
        try:
            fits.append(Fit(path))
        except (OSError, json.JSONDecodeError, KeyError) as e:
            print(f"error: '{path}': {e}", file=sys.stderr)
            sys.exit(2)
    default = ContactModelConfig()
    models = {"defaults": (np.asarray(default.load_gradient_per_m), default.model_error_m, default.spread_fraction)}
    for f in fits:
        models[f"fitted to {f['file']}"] = (
            np.asarray(f["fitted_load_gradient_per_m"]),
            f["ml_model_error_mm"] * 1e-3,
            f["ml_spread_fraction"],
        )
    for f in fits:
        _run, rows, P, delta, area = _Collisions(f["file"])
        f["mean_log_density_nats"] = {name: MeanLogDensity(rows, P, delta, area, *m) for name, m in models.items()}
    print(json.dumps(fits, indent=1))
    if args.json:
        WriteAtomically(args.json, (json.dumps(fits, indent=1) + "\n").encode())


if __name__ == "__main__":
    main()
