"""The payload sweep on Ray or Dask (whichever is installed; neither is a dependency of
flexarm). Scenarios are dicts and results are dicts of numbers and numpy arrays, so both
frameworks ship them as they are; each call releases the GIL while it runs.

    pip install "ray[default]"   # or: pip install "dask[distributed]"
    python python/examples/payload_sweep_ray_dask.py
"""

import numpy as np

import flexarm


def one(payload_kg: float) -> dict:
    r = flexarm.run({"arm": {"payload_kg": float(payload_kg)}, "simulation": {"horizon_s": 15.0}})
    return {"payload_kg": float(payload_kg), "gain_error": r["gain_error"], **r["metrics"]}


def main() -> None:
    payloads = np.linspace(0.0, 0.5, 11)
    try:
        import ray

        ray.init(ignore_reinit_error=True)
        remote = ray.remote(one)
        rows = ray.get([remote.remote(p) for p in payloads])
        engine = "Ray"
    except ImportError:
        try:
            from dask.distributed import Client

            with Client(processes=True) as client:
                rows = client.gather(client.map(one, list(payloads)))
            engine = "Dask"
        except ImportError:
            print("neither ray nor dask.distributed is installed: see the module docstring")
            return
    print(f"{engine}: {len(rows)} runs")
    for r in rows:
        print(f"{r['payload_kg']:5.2f} kg: gain error {r['gain_error']:.2e}, settling {r['settling_time_s']:.2f} s")


if __name__ == "__main__":
    main()
