"""The flight model: the paper's point mass, eqs. (3)-(5), Dryden turbulence, and the Dubins geometry of
bounded-curvature paths."""
