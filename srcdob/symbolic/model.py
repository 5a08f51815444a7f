"""The two-inertia model from its equations of motion: P_MM, P_LM, P_ML, P_LL (eqs. (1)–(6)).

Convention (reconstructed from eqs. (1), (2), (5) and the 60 Hz resonance of Table I): the spring
K sits on the motor side of the gear (the timing belt between motor and harmonic gear, Fig. 2)
and the disturbances oppose the drive (the DOB convention of eqs. (16), (19))::

    J_M s² θ_M + B_M s θ_M = T_M − d_M − K (θ_M − n θ_L)
    J_L s² θ_L + B_L s θ_L = n K (θ_M − n θ_L) − d_L

``P_ML`` and ``P_LL`` are the responses to a load-side torque acting *on* the load, so that
θ_M = P_MM (T_M − d_M) − P_ML d_L and θ_L = P_LM (T_M − d_M) − P_LL d_L; this is the sign in
which the paper prints eqs. (3) and (4).

>>> plant = derive_plant()
>>> plant.P_LM.numer.as_expr()
K*n
>>> plant.P_LM.denom == plant.D_M
True
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

from sympy.polys.matrices import DomainMatrix
from sympy.polys.rings import PolyElement

from srcdob.symbolic.ratio import Ratio, poly_ring, ring_gens

__all__ = ["NOMINAL", "Plant", "derive_plant", "gen", "plant_of", "polynomial_determinant"]

# the paper's names of the nominal values (J_Mn is J_{Mn}, K_n is K_n)
NOMINAL = {"J_M": "J_Mn", "B_M": "B_Mn", "J_L": "J_Ln", "B_L": "B_Ln", "K": "K_n"}


def gen(name: str) -> Ratio:
    """One generator as a :class:`Ratio` (``gen("J_M")``)."""
    return Ratio.of(ring_gens(name)[0])


@dataclass(frozen=True)
class Plant:
    """Transfer functions of a two-inertia plant (eqs. (1)–(4)), all over D_M (eq. (5)).

    ``M`` is the matrix of the equations of motion, ``M(s)·[θ_M, θ_L]ᵀ = [T_M − d_M, −d_L]ᵀ``.
    """

    P_MM: Ratio
    P_LM: Ratio
    P_ML: Ratio
    P_LL: Ratio
    D_M: PolyElement
    M: tuple[tuple[PolyElement, PolyElement], tuple[PolyElement, PolyElement]]
    nominal: bool

    def items(self) -> list[tuple[str, Ratio]]:
        return [(k, getattr(self, k)) for k in ("P_MM", "P_LM", "P_ML", "P_LL")]


@cache
def derive_plant(nominal: bool = False) -> Plant:
    """Solve the equations of motion (Cramer's rule) for the four transfer functions.

    With ``nominal=True`` the parameters carry the subscript n (J_Mn, …), as in P_MMn.
    """
    names = tuple(NOMINAL[k] if nominal else k for k in ("J_M", "B_M", "J_L", "B_L", "K"))
    return plant_of(names, nominal=nominal)


@cache
def plant_of(names: tuple[str, str, str, str, str], nominal: bool = False) -> Plant:
    """The plant whose (J_M, B_M, J_L, B_L, K) are the generators ``names`` (e.g. the nominal
    values with the true stiffness: ``("J_Mn", "B_Mn", "J_Ln", "B_Ln", "K")``)."""
    s, J_M, B_M, J_L, B_L, K, n = ring_gens("s", *names, "n")
    M = (
        (J_M * s**2 + B_M * s + K, -n * K),
        (-n * K, J_L * s**2 + B_L * s + n**2 * K),
    )
    D_M = M[0][0] * M[1][1] - M[0][1] * M[1][0]  # eq. (5)
    over = Ratio(poly_ring().one, ((tuple(sorted(D_M.items())), D_M, 1),))
    # inverse of M is adj(M)/D_M; T_M − d_M enters the motor row, −d_L the load row
    return Plant(
        P_MM=over * M[1][1],
        P_LM=over * (-M[1][0]),
        P_ML=over * (-M[0][1]),
        P_LL=over * M[0][0],
        D_M=D_M,
        M=M,
        nominal=nominal,
    )


def polynomial_determinant(rows: list[list[PolyElement]]) -> PolyElement:
    """Exact determinant of a square polynomial matrix (sympy's fraction-free elimination)."""
    domain = poly_ring().to_domain()
    matrix = DomainMatrix(
        [[domain.convert(entry) for entry in row] for row in rows],
        (len(rows), len(rows[0])),
        domain,
    )
    return poly_ring()(matrix.det())
