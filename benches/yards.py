#!/usr/bin/env python3
"""Generated yards: construction sites of N workers on a 4 m grid, for the scale benchmarks.

Each worker stands on the grid and faces east or west (a seeded choice), wants the tool from
the front, and has the shorthand's body, handover and behind boxes. Two refill stations sit in
opposite corners; the vehicle carries 3 tools. The same generator as `tests/common`'s `yard`.

    python3 benches/yards.py OUT_DIR                 # yard-4, -6, -8, -12, -16 and -20
    python3 benches/yards.py OUT_DIR --n 12 --horizon 170 --seed 3
"""
import argparse
import math
import pathlib

# Operators -> (horizon s, T_s s, seed): long enough to be satisfiable; 10 minutes for the
# largest. yard-6 has 900 samples (90 s at T_s = 0.1 s).
YARDS = {
    4: (80, 0.05, 1),
    6: (90, 0.1, 6),
    8: (130, 0.05, 2),
    12: (170, 0.05, 3),
    16: (225, 0.05, 4),
    20: (600, 0.05, 5),
}


def lcg(x):
    return (x * 6364136223846793005 + 1442695040888963407) % 2**64


def yard(n, horizon, ts, seed):
    cols = math.ceil(math.sqrt(n))
    rows = -(-n // cols)
    w, h = 4.0 * cols + 4.0, 4.0 * rows + 4.0
    text = (
        f'# A generated yard: {n} workers on a 4 m grid, two refill stations in opposite\n'
        f'# corners, 3 tools on board (benches/yards.py --n {n} --horizon {horizon} --sample-time {ts} --seed {seed}).\n'
        f'name = "yard-{n}"\n\n[timing]\nhorizon = {float(horizon)}\nsample_time = {ts}\n'
        'handover_time = 3.0\nrefill_time = 3.0\napproach_window = 2.0\n\n'
        '[vehicle]\nstart = [1.0, 1.0, 1.0]\nmax_velocity = 1.5\nmax_acceleration = 1.2\n'
        'capacity = 3\n\n'
        f'[workspace]\nmin = [0.0, 0.0, 0.3]\nmax = [{w}, {h}, 5.0]\n\n'
        '[[stations]]\nname = "south"\nmin = [0.7, 0.2, 0.7]\nmax = [1.3, 0.8, 1.3]\n\n'
        f'[[stations]]\nname = "north"\nmin = [{w - 1.3}, {h - 0.8}, 0.7]\n'
        f'max = [{w - 0.7}, {h - 0.2}, 1.3]\n'
    )
    x = lcg(seed)
    for i in range(n):
        x = lcg(x)
        heading = "0.0" if (x >> 33) % 2 == 0 else "3.141592653589793"
        text += (
            f'\n[[operators]]\nname = "w{i}"\n'
            f'position = [{4.0 + 4.0 * (i % cols)}, {4.0 + 4.0 * (i // cols)}, 0.0]\n'
            f'heading = {heading}\napproach = ["front"]\n'
        )
    return text


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", type=pathlib.Path)
    ap.add_argument("--n", type=int, help="one yard of N workers (default: every size above)")
    ap.add_argument("--horizon", type=float, help="its horizon, s (default: the table's)")
    ap.add_argument("--sample-time", type=float, help="its T_s, s (default: the table's)")
    ap.add_argument("--seed", type=int, help="its seed (default: the table's)")
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    sizes = [a.n] if a.n else sorted(YARDS)
    for n in sizes:
        horizon, ts, seed = YARDS.get(n, (20 * n + 60, 0.05, n))
        horizon = a.horizon or horizon
        ts = a.sample_time or ts
        seed = a.seed if a.seed is not None else seed
        path = a.out / f"yard-{n}.toml"
        path.write_text(yard(n, int(horizon) if float(horizon).is_integer() else horizon, ts, seed))
        print(path)


if __name__ == "__main__":
    main()
