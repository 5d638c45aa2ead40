"""A payload sweep with multiprocessing.Pool: each worker runs one scenario (a dict), results
(dicts of numbers and numpy arrays) come back pickled. `flexarm.sweep` does the same on all
cores inside Rust; this is the pattern for arbitrary Python-side variations.

    python python/examples/payload_sweep_multiprocessing.py
"""

import multiprocessing

import numpy as np

import flexarm


def one(payload_kg: float) -> dict:
    r = flexarm.run({"arm": {"payload_kg": payload_kg}, "simulation": {"horizon_s": 15.0}})
    return {"payload_kg": payload_kg, "gain_error": r["gain_error"], **r["metrics"]}


if __name__ == "__main__":
    payloads = np.linspace(0.0, 0.5, 11)
    with multiprocessing.Pool() as pool:
        rows = pool.map(one, payloads)
    print("payload [kg]  gain error  settling [s]  overshoot [%]  vibration < 1 % after [s]")
    for r in rows:
        print(f"{r['payload_kg']:11.2f}  {r['gain_error']:10.2e}  {r['settling_time_s']:12.2f}  {r['overshoot_percent']:13.2f}  {r['vibration_decay_time_s']:10.2f}")
