"""Constants of the LDP force model (spec §5), with their sources.

The interaction sign tables are the paper's Table 9, identical to
``reference_constants.json`` of the FZJ Push data folder (a test checks this).
Table layout: ``[label of person n][label of neighbour j][loc]`` with loc 0 = 'fore'
(neighbour ahead: x_j > x_n for θ, y_j > y_n for φ) and 1 = 'back'.
θ label: 0 if |θ| < 0.1 rad, 1 if θ > 0, 2 if θ < 0.
φ label: 0 if |φ| < 0.1 rad, 1 if φ < 0, 2 if φ > 0.
"""

from __future__ import annotations

#: PD gains on the state ``s = [ẋ, ẏ, θ, φ]`` (paper).
KP = (30.0, 30.0, 1500.0, 1500.0)
KD = (4.0, 4.0, 200.0, 200.0)
#: Ground friction coefficient (N·s/m), the learnable μ's initial value.
FRICTION = 100.0
#: Analytic repulsion U = u·exp(−b/σ) (paper) and the neighbour radius (m).
REPULSION_U = 150.0
REPULSION_SIGMA = 0.5
NEIGHBOUR_RADIUS = 0.5
#: Body contact between hips (artist scenes): spring-damper below this horizontal hip
#: distance (m), stiffness N/m, damping N·s/m. Chosen so that a 400 N push at the back of a
#: 0.4 m line keeps every hip pair ≥ 0.15 m apart (tests/core/test_plausibility.py).
CONTACT_DISTANCE = 0.25
CONTACT_STIFFNESS = 8000.0
CONTACT_DAMPING = 800.0
#: Depth (m) over which the contact damping grows from 0 to full: the force is continuous
#: in the people's positions (a hard onset made a 1 mm move change a line's motion by cm).
CONTACT_RAMP = 0.02
#: Friction between people in contact (N·s/m): a damper on the contact points' relative
#: sliding across the contact normal. Without it a line is laterally unstable (a 1 mm
#: sideways offset turned the normal and changed the line's motion by 1.8 cm); chosen on
#: the validation group trials (artist group MPJPE 0.119 m without, 0.113 at 150, 0.110 at
#: 400, 0.109 at 800, where a step flip made the 1 mm continuity check jump by 28 cm).
CONTACT_TANGENTIAL_DAMPING = 400.0
#: Contact points above the hip along the rod (m): the hip itself and the chest (the neck
#: is ~0.5 m above the hip), so that leaning torsos do not pass into each other.
CONTACT_OFFSETS = (0.0, 0.4)
#: Constant interaction torque magnitudes on θ and φ (N·m, paper).
K_THETA = 100.0
K_PHI = 50.0
LABEL_THRESHOLD = 0.1
#: Rod-length limits (m): the original model used [0.871, 1.075]; widened to cover the
#: data (0.871–1.119 m observed). Per-frame change bound (m) as in the original.
ROD_MIN = 0.85
ROD_MAX = 1.12
ROD_STEP_MAX = 0.01

THETA_SIGNS = (
    ((0, 0), (0, 1), (-1, 0)),
    ((-1, 0), (-1, 1), (-1, 0)),
    ((0, 1), (0, 1), (-1, 1)),
)
PHI_SIGNS = (
    ((0, 0), (0, -1), (1, 0)),
    ((1, 0), (1, -1), (1, 0)),
    ((0, -1), (0, -1), (1, -1)),
)

#: Standardisation of the 10 interaction-MLP inputs (reference_constants.json), order
#: [x_nj, y_nj, ẋ_nj, ẏ_nj, θ_n, θ_j, φ_n, φ_j, θ̇_nj, φ̇_nj] with ``a_nj = a_n − a_j``.
INTERACTION_MEAN = (
    -0.4295350909233093, 0.02033306658267975, 0.0023234558757394552, 0.0024708276614546776,
    0.08397796750068665, 0.05573735386133194, 0.003219662234187126, 0.005268877372145653,
    0.005178976338356733, -0.000556242885068059,
)  # fmt: skip
INTERACTION_STD = (
    0.18877051770687103, 0.22592829167842865, 0.5111279487609863, 0.266588032245636,
    0.0780416950583458, 0.058170732110738754, 0.037100259214639664, 0.03280944004654884,
    0.47666075825691223, 0.29129451513290405,
)  # fmt: skip
