"""The evidence under a band: survival curves at the edges of the envelope's unsafe bands.

What this protects: the report picks, for each unsafe band at the operating weight on bit, the
band's first and last lattice speed and the speed beside each (not every speed, not another
weight on bit's), one line per candidate whose band it is; the Kaplan-Meier band of every curve
lies around its curve; without a band there is no figure.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline.analysis.rates.tables import _survival_rows
from pipeline.report.rate_sections import _near_band_survival


def _survival(rpms, wobs=(20000.0, 30000.0), candidates=("a", "b")) -> pd.DataFrame:
    rows = []
    for candidate in candidates:
        for wob in wobs:
            for rpm in rpms:
                rows.append({"scenario": f"envelope/{candidate}/wob={wob:g}/rpm={rpm:g}", "candidate": candidate,
                             "case": "envelope", "rpm": rpm, "weight_on_bit": wob, "event": "contact", "t": 50.0,
                             "survival": 1.0, "survival_low": 1.0, "survival_high": 1.0, "fitted": 1.0,
                             "burn_in_s": 50.0})
    return pd.DataFrame(rows)


def test_the_edges_of_each_band_at_the_operating_weight_on_bit_are_shown():
    survival = _survival([float(r) for r in range(40, 51)])
    bands = pd.DataFrame([
        {"candidate": "a", "weight_on_bit": 20000.0, "kind": "unsafe", "rpm_from": 44.0, "rpm_to": 46.0},
        {"candidate": "a", "weight_on_bit": 20000.0, "kind": "safe", "rpm_from": 40.0, "rpm_to": 43.0},
        {"candidate": "b", "weight_on_bit": 30000.0, "kind": "unsafe", "rpm_from": 41.0, "rpm_to": 41.0},
    ])
    near = _near_band_survival(survival, bands, 20000.0)
    assert sorted(near["rpm"].unique()) == [43.0, 44.0, 46.0, 47.0]
    assert set(near["candidate"]) == {"a"} and set(near["weight_on_bit"]) == {20000.0}
    assert list(dict.fromkeys(near["point"])) == ["43 rpm, 20 kN", "44 rpm, 20 kN", "46 rpm, 20 kN", "47 rpm, 20 kN"]
    # without a band at the operating weight on bit, the bands elsewhere are shown
    elsewhere = _near_band_survival(survival, bands[bands["candidate"] == "b"], 20000.0)
    assert sorted(elsewhere["rpm"].unique()) == [40.0, 41.0, 42.0] and set(elsewhere["candidate"]) == {"b"}
    assert _near_band_survival(survival, bands[bands["kind"] == "safe"], 20000.0) is None


def test_the_kaplan_meier_band_holds_its_curve():
    rng = np.random.default_rng(3)
    bounds = np.linspace(0.0, 600.0, 13)
    onsets = rng.exponential(900.0, size=400)
    first = np.full((400, 12), np.nan)
    seen = onsets < 600.0
    first[np.flatnonzero(seen), np.searchsorted(bounds, onsets[seen], side="right") - 1] = onsets[seen]
    rows = pd.DataFrame(_survival_rows("contact", first, bounds, np.full(400, 600.0), 1, 4.0))
    assert (rows["survival_low"] <= rows["survival"] + 1e-12).all()
    assert (rows["survival"] <= rows["survival_high"] + 1e-12).all()
    assert (rows["survival_high"] - rows["survival_low"]).iloc[-1] > 0.02  # a real band, not a line
    assert (rows["survival_low"] > 0).all() and (rows["survival_high"] <= 1).all()
