"""A fleet-sizing sweep from Python, drawn as a plot.

How many robots does the seed warehouse need? Every fleet size runs with
three seeds; the plot shows orders delivered per hour against fleet size,
the median and the spread, and where one more robot stops paying.

    python examples/sizing_sweep.py sizing.png   # needs matplotlib: pip install -e '.[render]'
"""

import statistics
import sys

import matplotlib

matplotlib.use("Agg")  # no window: draw to a file
import matplotlib.pyplot as plt  # noqa: E402

import fleet  # noqa: E402


def sweep(sizes, seeds, steps=300):
    """Orders per hour of every (fleet size, seed) run."""
    base = fleet.RunConfig(steps=steps)  # every other setting: fleet's defaults, as the CLI has them
    return {n: [fleet.simulate(base.replace(robots=n, seed=s)).metrics["orders_per_hour"] for s in seeds]
            for n in sizes}


def draw(results, path):
    sizes = sorted(results)
    median = [statistics.median(results[n]) for n in sizes]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.fill_between(sizes, [min(results[n]) for n in sizes], [max(results[n]) for n in sizes], alpha=0.3,
                    label="min..max over seeds")
    ax.plot(sizes, median, marker="o", label="median")
    ax.set_xlabel("robots")
    ax.set_ylabel("orders delivered per hour")
    ax.set_title("seed map, pickpack orders")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return median


if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "sizing.png"
    results = sweep(sizes=[1, 2, 4, 6, 8], seeds=range(3))
    for n, m in zip(sorted(results), draw(results, out), strict=True):
        print(f"{n:>2} robots: {m:.0f} orders per hour (median of {len(results[n])} seeds)")
    print(f"plot: {out}")
