"""The published figures of seed 003 chapter 4 that the drag-free report sets beside its own."""

#: seed 003, Tables 4.6-4.8 (per fuel level 95 %, 50 %, 5 %)
STUDY = {
    "high": {"imparted_velocity_mm_s": [-0.30795, -0.35244, -0.43695], "firings": [423, 484, 583],
             "fuel_kg": [0.35749, 0.35741, 0.35767], "six_month_kg": [1055.7, 1055.5, 1056.3],
             "max_thrust_ms": [105.01, 91.76, 76.24], "min_thrust_ms": [104.06, 90.93, 75.53],
             "max_coast_s": [19.392, 16.942, 14.075], "min_coast_s": [7.591, 6.248, 5.347],
             "total_thrust_s": [43.793, 43.783, 43.815], "max_drag_estimate_um_s2": [86.140, 112.82, 163.44],
             "min_drag_estimate_um_s2": [31.781, 41.624, 60.302]},
    "low": {"imparted_velocity_mm_s": [-0.23957, -0.27417, -0.32999], "firings": [395, 451, 543],
            "fuel_kg": [0.25839, 0.25850, 0.25857], "six_month_kg": [763.07, 763.39, 763.60],
            "max_thrust_ms": [81.84, 71.51, 59.42], "min_thrust_ms": [81.19, 69.94, 58.94],
            "max_coast_s": [24.959, 21.813, 18.134], "min_coast_s": [7.058, 6.167, 5.123],
            "total_thrust_s": [31.653, 31.667, 31.675], "max_drag_estimate_um_s2": [67.889, 88.916, 128.81],
            "min_drag_estimate_um_s2": [19.192, 25.136, 36.416]},
}
STUDY_DENSITY = {"high": (6e-10, 17e-10), "low": (3.5e-10, 11.5e-10)}          # kg/m^3 at 160 km (§4.4.2)
STUDY_DRAG = {"high": (-30e-6, -180e-6), "low": (-20e-6, -140e-6)}             # along-track, m/s^2
TABLE_4_8 = {"worst": {"this report": 1056.0, "Keating et al. 1986": 1051.0, "Ray & Jenkins 1981": 986.0},
             "best": {"this report": 763.0, "Keating et al. 1986": None, "Ray & Jenkins 1981": 566.0}}
