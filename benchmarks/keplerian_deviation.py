"""How Keplerian the gravity well is: precession and period error against l, quadrature and
integration, for the paper's surface 5 (GM = g = 1, k = 0) and orbits of eccentricity 0.3.

Prints JSON and writes the figure (default docs/keplerian_deviation.png).

    python benchmarks/keplerian_deviation.py [--out docs/keplerian_deviation.png]
"""

import argparse
import json

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

from spherejax import kepler, plot  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/keplerian_deviation.png")
    args = parser.parse_args()
    table = kepler.well_deviation([2.0, 3.0, 5.0, 10.0, 20.0, 50.0, 100.0], 0.3, measure=True)
    table = {name: np.asarray(values) for name, values in table.items()}
    fig = plot.keplerian_deviation(
        table["l"],
        table["precession"],
        table["period_error"],
        table["measured_precession"],
        table["measured_period_error"],
    )
    fig.savefig(args.out, dpi=100, bbox_inches="tight")
    print(json.dumps({name: values.tolist() for name, values in table.items()}, indent=2))


if __name__ == "__main__":
    main()
