"""Index constants and argument lists shared by the 3D kernel (:mod:`tikwrc.kernels.frame3d`)
and the driver that fills its arrays (:mod:`tikwrc.solve.frame_kernels`). Plain integers, no
Taichi import.

Springs: wheel w (in the order of the wheels along x) has spring ``2w`` (vertical) and
``2w + 1`` (lateral); each spring's row reads SLOTS DOFs, the vehicle's first (the wheel's
vertical or its wheelset's lateral DOF, weight 1), then its rail element's (vertical: uy_a,
rz_a, uy_b, rz_b; lateral: uz_a, ry_a, uz_b, ry_b, rx_a, rx_b; weights minus the rail point's).
"""

F64, I32 = "f64", "i32"

#: DOFs a spring's row reads
SLOTS = 7

# the real parameters ``fp``: Newmark's a0…a5, γ, dt, HHT-α's α and 1 + α, the speed (m/s), the
# PCG tolerance (relative residual), the preconditioner's window along the rails (m)
FP_A0, FP_A1, FP_A2, FP_A3, FP_A4, FP_A5, FP_GAMMA, FP_DT, FP_ALPHA, FP_SCALE, FP_SPEED, FP_TOLERANCE, FP_WINDOW = (
    range(13))
N_FP = 13
# the integer parameters ``fi``: DOFs, wheels, the capacitance's half-bandwidth (springs), PCG's
# iteration limit, the contact passes' limit
FI_DOF, FI_WHEELS, FI_BAND, FI_MAX_ITERATIONS, FI_MAX_PASSES = range(5)
N_FI = 5
# the matrices of the CSR ``mat_ptr`` (3, DOFs + 1) rows: M, C, K (each its own pattern, their
# entries one after the other in ``mat_col`` and ``mat_val``)
MAT_M, MAT_C, MAT_K = range(3)

# the per-step counts ``cnt`` (chunk, 4): contact passes, PCG iterations, unsettled, failure code
CNT_PASSES, CNT_ITERATIONS, CNT_UNSETTLED, CNT_FAILURE = range(4)
N_CNT = 4
#: failure codes: a preconditioner pivot not positive, PCG not converged within its limit
FAIL_PIVOT, FAIL_PCG = 1, 2

# the DOF vectors ``dw``: the right-hand side, a scatter of Gᵀ p (or b − Gᵀ λ), its solve, the
# factor's scratch, the pass's u
DW_RHS, DW_VEC, DW_SOLVED, DW_TMP, DW_TRIAL_U = range(5)
N_DW = 5
# the springs' vectors ``sw``: profile, x, PCG's λ (the springs' forces, kept from step to step
# as the next one's first iterate), residual, preconditioned residual, direction and product
SW_PROF, SW_X, SW_LAM, SW_RES, SW_Z, SW_DIR, SW_PROD = range(7)
N_SW = 7

ARGUMENTS: dict[str, dict[str, tuple[str, int]]] = {
    # the constant model: parameters; the CSRs of M, C and K over every DOF; the factor
    # (permutation, L's strict lower part and Lᵀ's strict upper part, D: ``P A Pᵀ = L D Lᵀ``);
    # the vehicles' weight; per wheel x at t = 0, rail line, vehicle DOFs and their table indices
    # (vertical, lateral), per spring its stiffness; per rail line its node x, node count and
    # railhead height, per element its ten DOFs (−1 held) and their table indices; the table
    # of A⁻¹ (row q: columns t_lo ≤ p < t_hi at t_off + p − t_lo of t_val)
    "model": {"fp": (F64, 1), "fi": (I32, 1), "mat_ptr": (I32, 2), "mat_col": (I32, 1), "mat_val": (F64, 1),
              "perm": (I32, 1), "l_ptr": (I32, 1), "l_col": (I32, 1), "l_val": (F64, 1), "lt_ptr": (I32, 1),
              "lt_col": (I32, 1), "lt_val": (F64, 1), "d": (F64, 1),
              "loads": (F64, 1),
              "w_x0": (F64, 1), "w_line": (I32, 1), "w_dof": (I32, 2), "w_tab": (I32, 2), "c_k": (F64, 1),
              "line_x": (F64, 2), "line_n": (I32, 1), "line_head": (F64, 1), "e_dof": (I32, 3),
              "e_tab": (I32, 3), "t_lo": (I32, 1), "t_hi": (I32, 1), "t_off": (I32, 1), "t_val": (F64, 1)},
    # the state at t_n: u, v, a, HHT-α's internal forces, each wheel's contact status
    "state": {"u": (F64, 1), "v": (F64, 1), "a": (F64, 1), "fint": (F64, 1), "status": (I32, 1)},
    # scratch: the DOF vectors ``dw`` (DW_*, DOFs), the springs' rows, the springs' vectors ``sw``
    # (SW_*, springs), the capacitance band, the trial and new statuses and those seen
    "work": {"dw": (F64, 2), "c_dof": (I32, 2), "c_tab": (I32, 2), "c_w": (F64, 2), "sw": (F64, 2),
             "cap": (F64, 2), "trial": (I32, 1), "new": (I32, 1), "seen": (I32, 2)},
    # a chunk: the rails' profiles under the wheels (vertical, lateral) given; u, the wheels'
    # forces (vertical, lateral), statuses and the counts returned
    "history": {"prof": (F64, 3), "h_u": (F64, 2), "h_force": (F64, 3), "h_contact": (I32, 2), "cnt": (I32, 2)},
}
#: every array's name, role by role
ARRAY_NAMES = tuple(name for members in ARGUMENTS.values() for name in members)
#: the arrays' shapes (tikwrc.kernels.packs: the kernel takes every array flat) follow the
#: integer parameters in ``fi``
SHAPES = ("fi", N_FI)
