"""Numeric data of the case studies, exactly as printed in the thesis.

Sections 2.5, 3.5, 4.7 and Appendices C, D.
"""

from __future__ import annotations

import numpy as np

from ..systems import PolytopicSystem


def pressurizer_system() -> PolytopicSystem:
    """Industrial pressurizer, Appendix D / 4.7.1: 2 joint vertices, Ts = 5 s, C = [1e3, 0]."""
    A = [np.array([[0.9770, 0.0139], [0.0222, 0.9778]]),
         np.array([[0.9491, 0.0418], [0.0222, 0.9778]])]
    B2 = [1e-2 * np.array([[0.4218], [0.0]]), 1e-2 * np.array([[1.27], [0.0]])]
    B1 = [1e-4 * np.array([[0.2940, 0.0], [0.0, -0.0007]]),
          1e-4 * np.array([[0.8821, 0.0], [0.0, -0.0007]])]
    C = np.array([[1e3, 0.0]])
    return PolytopicSystem(A=A, B1=B1, B2=B2, C=C, D1=np.zeros((1, 2)), D2=np.zeros((1, 1)), dt=5.0)


#: Pressurizer constraint data (4.7.1): |w1| ≤ 70, |w2| ≤ 1.5e4, |x1| ≤ 1, |x2| ≤ 2, |u| ≤ 1.7.
PRESSURIZER_W = np.array([70.0, 1.5e4])
PRESSURIZER_X = np.array([1.0, 2.0])
PRESSURIZER_U = np.array([1.7])


def unstable_system() -> PolytopicSystem:
    """Unstable LPV example, 4.7.2: 2 joint vertices, Ts = 1."""
    A = [np.array([[0.8, 0.1], [0.3, 1.2]]), np.array([[1.1, 0.2], [0.1, 0.8]])]
    B1 = np.array([[0.15], [1.0]])
    B2 = [np.array([[0.1], [1.0]]), np.array([[0.2], [1.5]])]
    C = [np.array([[0.6, 0.3]]), np.array([[0.7, 0.3]])]
    D1 = [np.array([[-0.3]]), np.array([[0.3]])]
    return PolytopicSystem(A=A, B1=B1, B2=B2, C=C, D1=D1, D2=np.zeros((1, 1)), dt=1.0)


#: Unstable example constraint data (4.7.2): |xi| ≤ 5, |u| ≤ 1, |w| ≤ 0.3.
UNSTABLE_X = np.array([5.0, 5.0])
UNSTABLE_U = np.array([1.0])
UNSTABLE_W = np.array([0.3])

#: Thesis values used as references (never as results).
THESIS = {
    "pressurizer": {"gamma_a": 0.11887, "gamma_b": 3.1712, "gamma_hat": 0.5957, "lam": 2,
                    # Lemma 4.4 bound from the printed gammas, sqrt((5*0.11887^2+3.1712^2)/6)
                    "lemma44": 1.299,
                    "gamma_c": 0.5806, "u0_Ka": 90.4, "x0": [-1.0, -1.0]},
    "unstable-lpv": {"gamma_a": 0.6093, "gamma_b": 2.0646, "lemma44": 0.9261,
                     "gamma_hat": 0.7721, "lam": 15, "gamma_c": 0.7763, "x0": [-4.4, 2.6]},
}
