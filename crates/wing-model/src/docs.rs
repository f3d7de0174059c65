//! # Model documentation: derivations, checks against the paper, and evidence
//!
//! "The paper" is Wu, Tong, Zhang, Zhao, *Design and Dynamic Analysis of a Spanwise Morphing
//! Wing for Mars Exploration*, Aerosp. Sci. Technol. (2024), doi:10.1016/j.ast.2024.109586;
//! section and equation numbers are the paper's. Every claim below is checked by a test named in
//! brackets (`tests/deployment.rs`, `tests/cli.rs`, the unit tests, and the independent SciPy
//! checks in `tests/wing/` of the repository).
//!
//! ## 1. Coordinates, indices, units
//!
//! * Unit index 1 is the **root** unit (its inboard rib is the fixed inner segment), index n the
//!   **tip** unit. The paper prints multi-unit times "from the free end to the fixed end", i.e.
//!   tip first; tables below give both orders where it matters.
//! * `nonlinear`, `coupled`: theta, the angle between a rotating rod and the span line (rad);
//!   pi/2 = fully folded (rib spacing 66 mm), 0 = fully expanded (144 mm) (paper 2.1, 3.1).
//! * `paper-chain`: x_i, the displacement of spring-slider i from its equilibrium (m), negative
//!   before equilibrium; the sliders start at x_i = -78 mm (the stroke). Internally the crate
//!   integrates xi = -x so that all models share "positive = not yet deployed".
//! * Time is seconds after release of the dragrope. Energies in J, SI throughout; spanwise
//!   distances are along the span line, outboard positive.
//! * Mapping of the chain onto the unit geometry (for [`crate::Snapshot`]):
//!   theta_i = (pi/2) (-x_i / stroke), i.e. linear in x, so that the chain's harmonic motion
//!   becomes an angle history of the same shape, theta = pi/2 at release and 0 at equilibrium;
//!   rib spacing then follows from the Sarrus geometry, x_folded + 2 l cos(theta). The linear
//!   map is used because the geometric one, x = 2 l (cos theta - 1), is stationary at theta = 0
//!   (dead centre): a slider arriving at x = 0 with finite speed would need an infinite rod
//!   rate there. With the default energy-equivalent mass, (k/2) x^2 = K theta^2 holds for every
//!   x under this map (see 3.).
//!
//! ## 2. The single unit (`nonlinear`, paper 3.1)
//!
//! ### Kinetic energy, eq. (8)-(16): confirmed
//! One Sarrus pair, rod 1 hinged on the fixed rib at the origin, rod 2 on the moving rib at
//! (2 l cos theta, 0), knee at (l cos theta, l sin theta). Centres: rod 1 at
//! (l/2)(cos, sin), speed (l/2) theta' (eq. (12)); rod 2 at (3l/2 cos, l/2 sin), speed
//! (l/2) sqrt(1 + 8 sin^2 theta) theta' (eq. (13)); J = m2 l^2 / 12 (eq. (14)-(15)); moving rib
//! speed 2 l sin(theta) theta' (eq. (11)). Summing, T2 = m2 l^2 theta'^2 (1/3 + sin^2 theta) per
//! pair and T = T1 + 3 T2 = [(2 m1 + 3 m2) sin^2 theta + m2] l^2 theta'^2, exactly eq. (16)
//! (test `model::tests::one_unit_kinetic_energy_is_eq16`, `coupled_mass_matrix_matches_body_kinematics`).
//!
//! ### Potential energy, eq. (17)-(23): eq. (22) is inconsistent with eq. (23)
//! Eq. (17) counts six springs, three mountain creases and two valley creases,
//! V = 6 V1 + 3 V2 + 2 V3, each V = (1/2)(stiffness)(rotation)^2 (eq. (19)-(21)). With eq. (22)
//! as printed (every rotation equal to theta) this gives V = (3 k1 + 2.5 k s) theta^2, not the
//! printed eq. (23) V = (3 k1 + 7 k s) theta^2. Eq. (23) and the Lagrangian eq. (24) follow if the
//! three mountain creases turn through **2 theta** (the two skin panels meeting at a mountain
//! crease each tilt by theta, in opposite senses) and the valley creases through theta:
//! 3 (1/2) k s (2 theta)^2 + 2 (1/2) k s theta^2 = 7 k s theta^2. The crate follows eq. (23)/(24),
//! the stated Lagrangian, with k1 from eq. (18), k1 = E d^4 / (64 D_m N)
//! (test `params::tests::spring_rate_eq18`). Since k and s are defaults of ours, the choice only
//! scales the crease share of the stiffness; it is documented so that a measured k is entered
//! consistently.
//!
//! ### Equation of motion, eq. (25)-(26): the printed sign is wrong
//! With L = A(theta) theta'^2 - K theta^2, A = [(2 m1 + 3 m2) sin^2 theta + m2] l^2,
//! K = 3 k1 + 7 k s, Lagrange's equation gives
//! 2 A theta'' + A'(theta) theta'^2 + 2 K theta = 0, so
//!
//! ```text
//! theta'' = -[(6 k1 + 14 k s) theta + (2 m1 + 3 m2) l^2 sin(2 theta) theta'^2]
//!           / (2 l^2 [(2 m1 + 3 m2) sin^2 theta + m2])
//! ```
//!
//! Eq. (26) prints the same fraction **without the leading minus sign**; with it as printed the
//! spring would drive the unit away from theta = 0 and it would never deploy. The crate's closed
//! form is checked against Lagrange's equations evaluated by finite differences of T and V
//! (test `model::tests::forces_match_numerical_lagrange_equations`) and against SciPy's solution of
//! the same equation (tests/wing: `test_csv_trajectory_against_solve_ivp`).
//!
//! ### Numbers with the default parameters
//! Released at theta = 90 deg from rest, one unit first reaches theta = 0 after **0.13348 s**
//! (paper, Figure 16/18: 0.157 s; the masses, springs and creases are not given in the paper, so
//! only the order can be compared). Energy conservation gives the kinetic energy at theta = 0 in
//! closed form, K (pi/2)^2 = **8.227 mJ**, which the integrator reproduces to 1e-9
//! (test `single_unit_lock_energy_and_time`): 4.8 times the snap-fit's 1.7 mJ (paper 2.3), so the
//! single unit locks. With `--units N --model nonlinear` the crate runs N such units, each on a
//! fixed inboard rib (no coupling, the paper's implicit assumption): all lock together.
//!
//! ## 3. The paper's chain (`paper-chain`, paper 3.2)
//!
//! ### Equations, eq. (27)-(33): confirmed
//! n sliders of mass m in series from the fixed root, springs k; x_i is spring i's elongation,
//! x_1 at the root (eq. (28)): T = (m/2) sum_i (x_1' + ... + x_i')^2, V = (k/2) sum x_i^2, so
//! M_ij = m (n - max(i, j) + 1) (1-based) and K = k I. M^-1 is tridiagonal, giving
//! x_1'' = (k/m)(x_2 - x_1), x_i'' = (k/m)(x_{i-1} - 2 x_i + x_{i+1}), x_n'' = (k/m)(x_{n-1} -
//! 2 x_n), which are eq. (32) and (33) exactly. k/m is fixed by the single-unit time
//! t1 = pi / (2 sqrt(k/m)) = 0.1570 s (Figure 18): k/m = 100.13 s^-2.
//!
//! ### Initial condition
//! The paper does not state it. Every unit folded and released at rest, x_i(0) = -stroke for
//! all i (equal spring compressions), reproduces the printed numbers (below); other choices were
//! tried and do not: only the tip compressed gives 0.115 s at the tip, only the root compressed
//! 0.191 s at the root, and no ratio of initial compressions fits all three n = 3 times
//! (least-squares residuals of 0.001-0.015 s).
//!
//! ### Printed times against the exact solution (free system, no locks)
//! Exact first-equilibrium times from the modal solution ([`crate::linear`]); the integrator
//! agrees with it to 1e-9 s and along the whole trajectory to 1e-9 of the stroke
//! (test `paper_chain_integration_matches_exact_modal_solution`, tests/wing against
//! `scipy.linalg.eigh`).
//!
//! | n | unit (tip first) | printed | exact, t1 = 0.1570 s | diff | exact, k/m = 100 s^-2 |
//! |---|------------------|---------|----------------------|------|------------------------|
//! | 1 | 1                | 0.1570  | 0.15700              | 0    | 0.15708                |
//! | 2 | tip (2)          | 0.1916  | 0.19075              | -0.44 % | 0.19084             |
//! | 2 | root (1)         | 0.2640  | 0.26404              | +0.02 % | 0.26418             |
//! | 3 | tip (3)          | 0.1916  | 0.19149              | -0.06 % | **0.19158**         |
//! | 3 | middle (2)       | 0.3029  | 0.30277              | -0.04 % | **0.30292**         |
//! | 3 | root (1)         | 0.3960  | 0.36878              | **-6.9 %** | **0.36897**      |
//!
//! (test `paper_chain_reproduces_printed_times`, `k_over_m_100_reproduces_three_unit_digits`)
//!
//! * **0.3960 s (n = 3, fixed end) is not reproduced** by any initial condition or lock rule we
//!   tried (equal, tip-only, root-only compressions; fitted compressions; locks that conserve
//!   the other momenta or that keep the other velocities: 0.3558 and 0.3813 s). The exact value
//!   is 0.36878 s, and 0.3690 s with k/m = 100 s^-2: **0.3960 is 0.3690 with two digits
//!   transposed.** Evidence that the paper used k/m = 100 s^-2 (t1 = pi/20 = 0.15708 s, printed
//!   truncated as 0.1570): with it the three n = 3 times round to 0.1916, 0.3029 and 0.3690,
//!   four digits each, while t1 = 0.1570 gives 0.1915, 0.3028, 0.3688.
//! * **0.1916 s (n = 2, free end)** is 0.44 % above the exact 0.19075 s (0.19084 s with
//!   k/m = 100); it equals the printed n = 3 tip time to four digits, which suggests it was
//!   carried over from the n = 3 case. Within 1 %.
//! * The default keeps t1 = 0.1570 s, the printed value (`paper_chain.single_unit_time_s`);
//!   set it to 0.15707963 to use k/m = 100 s^-2.
//!
//! ### "The n-2 tip units of an n-unit wing have the times of the (n-1)-unit wing": approximate
//! The claim (end of 3.2) holds only approximately. For the innermost of the compared units the
//! relative difference is 0.39 % (n = 3), 0.63 % (4), 0.83 % (5), 0.97 % (6), 1.07 % (7),
//! 1.15 % (8), 1.20 % (9): above 1 % from n = 7. Units further out agree ever more closely
//! (5e-6 for the tip at n = 4, 1.6e-9 at n = 5, machine precision from n = 7): the tip reaches
//! equilibrium before a disturbance reflected from the root has travelled back to it
//! (test `paper_claim_on_tip_units_is_approximate`). The tip always deploys first and the times grow
//! towards the root, as the paper says.
//!
//! ### With locks
//! A lock stops x_i impulsively at x_i = 0 with the other generalised momenta conserved (a
//! perfectly plastic latch between sliders i-1 and i). Lock times (root first), 5 units:
//! 0.55507, 0.50917, 0.41058, 0.30265, 0.19149 s. The kinetic energy the latch takes,
//! (1/2) x_i'^2 / (M^-1)_ii, is m x_1'^2 / 2 at the root and m x_i'^2 / 4 elsewhere; with the
//! energy-equivalent mass (below) the outboard latches see only 0.47-0.74 mJ, below the 1.7 mJ
//! of the paper's snap-fit, so **the chain predicts LOCK_FAILED for every unit but the root**,
//! whose latch takes 38.6 mJ (the whole outboard chain is stopped against it). The physical
//! `coupled` model locks all five (section 4). The chain is the paper's abstraction: use
//! `coupled` for lock margins.
//!
//! ### Equivalent mass
//! The paper gives only k/m. The crate needs m for energies: by default
//! (k/2) stroke^2 = K (pi/2)^2, the single unit's potential energy at release, which gives
//! m = 27.0 g and k = 2.70 N/m with the default unit (`paper_chain.equivalent_mass_kg`
//! overrides it). Times do not depend on m.
//!
//! ## 4. The coupled model (`coupled`): n nonlinear units in series
//!
//! ### Kinematics
//! Unit i (1 = root) has its own angle theta_i and rib spacing
//! s_i = x_folded + 2 l cos theta_i, so s_i' = g_i theta_i' with g_i = -2 l sin theta_i (eq. (11)).
//! Its inboard rib is unit i-1's moving rib (fixed for i = 1) and moves spanwise at
//! U_{i-1} = s_1' + ... + s_{i-1}'; the ribs translate without rotating (all three pairs of a
//! unit share theta_i). Relative to its inboard rib unit i moves exactly as the single unit of
//! section 2. The spanwise velocities are therefore
//!
//! * moving rib (m1): U_i = U_{i-1} + s_i';
//! * each of the three inboard rods (m2, centre at (l/2) cos theta_i): U_{i-1} + s_i'/4;
//! * each of the three outboard rods (centre at (3l/2) cos theta_i): U_{i-1} + 3 s_i'/4;
//!
//! and the lateral velocity of every rod centre is (l/2) cos(theta_i) theta_i' (perpendicular
//! to the span, in that pair's plane), its angular rate theta_i'.
//!
//! ### Kinetic and potential energy
//! Collecting the spanwise terms, every body's spanwise speed is sum_j c_bj s_j' with constant
//! coefficients c_bj in {1, 3/4, 1/4, 0}, so
//!
//! ```text
//! T = (1/2) s'^T C s' + (1/2) sum_i h(theta_i) theta_i'^2,
//! C = sum_bodies m_b c_b c_b^T                                   (constant, kg)
//! h(theta) = 6 [m2 (l/2)^2 cos^2 theta + m2 l^2 / 12] = m2 l^2 (3 cos^2 theta + 1) / 2
//!            (lateral translation and rotation of the six rods, kg m^2)
//! V = K sum_i theta_i^2,  K = 3 k1 + 7 k s  (eq. (23) for every unit)
//! ```
//!
//! i.e. M(theta) = G C G + diag(h), G = diag(g). Entry by entry, C_jk for j, k < i collects the
//! whole mass outboard of both (each body of unit i contributes m_b for j, k < i, m_b c_own for
//! j < i = k, m_b c_own^2 for j = k = i). For n = 1, (1/2) M = [(2 m1 + 3 m2) sin^2 + m2] l^2,
//! eq. (16) again. The matrix is checked against the kinetic energy summed body by body
//! (test `model::tests::coupled_mass_matrix_matches_body_kinematics`) and, independently, against a
//! SciPy model that builds M from the body positions by complex-step Jacobians and the velocity
//! terms by finite differences of M (tests/wing, `test_coupled_against_independent_derivation`:
//! lock times within 5e-11 s).
//!
//! ### Equations of motion
//! With T = (1/2) theta'^T M theta', dM/dtheta_k touching only row and column k and the diagonal,
//! Lagrange's equations reduce to
//!
//! ```text
//! M(theta) theta'' = -[ G C w + (1/2) h'(theta) theta'^2 + 2 K theta ],
//! w_j = g'_j theta_j'^2,  g'_j = -2 l cos theta_j,  h'(theta) = -(3/2) m2 l^2 sin(2 theta)
//! ```
//!
//! (the G' C G theta' terms of d(M theta')/dt and of dT/dtheta cancel). Checked against Lagrange's
//! equations by finite differences (test `model::tests::forces_match_numerical_lagrange_equations`)
//! and by energy conservation to 1e-8 (test `energy_conserved_before_first_lock`).
//!
//! ### Limits
//! * **n = 1** is exactly the `nonlinear` model (same M, same forces: lock times agree to 1e-12 s
//!   and trajectories to 1e-10 rad although computed by different code)
//!   (test `coupled_with_one_unit_is_the_nonlinear_model`).
//! * **Massless rods** (m2 = 0): C = m1 (n - max(i, j) + 1), T = (m1/2) sum_i (s_1' + ... +
//!   s_i')^2, which is the paper's eq. (28) with the rib spacings as coordinates: the paper's
//!   chain is this model with rigid-body rods removed and a spring linear in the spacing
//!   (test `model::tests::coupled_with_massless_rods_is_the_chain_in_spacing_coordinates`).
//! * **Small motions** about the expanded state: the linear chain built from the equivalent
//!   stiffness and mass, M(0) theta'' + 2 K theta = 0 ([`crate::model::Coupled::linearized`]).
//!   Because the rib spacing is stationary at theta = 0 (g(0) = 0), M(0) = diag(2 m2 l^2): **the
//!   units decouple**, every one oscillating with w0 = sqrt(K / (m2 l^2)) = 38.2 rad/s, first
//!   equilibrium after pi / (2 w0) = 0.0411 s. The nonlinear model agrees with it to
//!   O(theta0^2) (doubling theta0 quadruples the difference, as checked)
//!   (test `coupled_small_motion_agrees_with_linear_chain`). This is also why the paper's chain, whose
//!   series coupling acts through the spanwise displacement at first order, cannot describe the
//!   last part of the deployment: near full expansion a unit no longer moves the ribs outboard
//!   of it.
//!
//! ### Results with the default parameters (locks on, fold stop on)
//!
//! | n | lock times, root first (s) | lock kinetic energy, root first (mJ) |
//! |---|----------------------------|--------------------------------------|
//! | 1 | 0.13348                    | 8.227 |
//! | 2 | 0.23536, 0.14015           | 12.98, 3.473 |
//! | 3 | 0.33682, 0.24733, 0.14015  | 18.29, 2.922, 3.473 |
//! | 5 | 0.54056, 0.45316, 0.35051, 0.24733, 0.14015 | 29.18, 2.758, 2.804, 2.922, 3.473 |
//!
//! The tip deploys first and the times grow towards the root, as in the paper's chain; unlike
//! the chain, the k-th unit from the tip locks at the same time whatever n, except the root unit (each unit is held
//! folded by the reaction of the unit outboard of it, see section 6). Every unit of the default
//! five-unit wing locks (smallest margin: unit 2, 2.76 mJ against 1.7 mJ).
//!
//! **Design finding: the root lock takes the energy of the whole outboard segment.** At
//! theta_1 = 0 the root unit is at dead centre (g_1 = 0): the locked outboard segment, moving
//! spanwise, must come to rest there, and its kinetic energy flows back into the root unit's rods,
//! which the root latch then has to stop: 12.98 mJ for 2 units, 29.2 mJ for 5 (17 times the
//! snap-fit's 1.7 mJ), growing by about 5.4 mJ per unit. The paper warns (2.3) that too large an
//! assembly moment may damage the structure; the root lock is where that happens first.
//!
//! ## 5. Locks (paper 2.3, 3.1)
//!
//! A unit locks the first time its coordinate reaches 0. The event is located on the dense
//! output and refined by re-integrating the step and Newton's method on the re-integrated state
//! (the located theta is zero to round-off); lock times agree with a 1000x tighter run to 1e-8 s and
//! with SciPy's event location to 5e-11 s [`lock_event_location_precision`, tests/wing].
//! At the lock the unit's velocity is stopped impulsively (a perfectly plastic latch), the other
//! free units' generalised momenta are conserved, and the degree of freedom is removed. The
//! kinetic energy lost, T(before) - T(after) = (1/2) theta_i'^2 / (M^-1)_ii, is what the snap-fit
//! must absorb (`lock_kinetic_energy_j`); for one unit it is the unit's whole kinetic energy, as
//! the paper compares. In `nonlinear` and `coupled` a unit at theta = 0 is inertially decoupled
//! from the others (g = 0), so the others' velocities are unchanged and the energy is the rods'
//! m2 l^2 theta_i'^2. It is compared with `lock.energy_absorption_j`: at or above, LOCKED; below,
//! LOCK_FAILED — the unit is then taken to stall at theta = 0 short of the latch (the springs
//! are relaxed there, nothing drives it further), it stays rigid in the simulation, and the
//! wing's phase is FAULT from that instant. With `--no-lock` (`SimOptions { lock: false }`) the
//! system runs free; each unit's first equilibrium time is reported, with the energy a latch
//! would have had to take. The total T + V + (energy taken by locks and stop impacts) is
//! conserved through the whole run to 1e-8 (test `energy_balance_through_locks`).
//!
//! ## 6. The fold stop (`simulation.fold_stop`, `nonlinear` and `coupled`)
//!
//! In the coupled model the expanding tip unit pushes its inboard rib inboard (the reaction of
//! its accelerating rods and rib); free, its inboard neighbour would fold past 90 deg (by 2.9 deg
//! for 5 units), i.e. the rib spacing would drop below the folded 66 mm, which the stacked ribs
//! and folded rods do not allow. The crate therefore treats theta = 90 deg as a one-sided,
//! perfectly plastic stop:
//!
//! * units resting on it (theta = 90 deg, theta' = 0) are held or free according to the
//!   acceleration-level linear complementarity problem (stop reactions >= 0, accelerations away
//!   from the stop, one of the two zero), solved with Murty's principal pivoting method (exact for
//!   the positive definite M^-1 blocks);
//! * a held unit is released when its stop reaction falls to zero (an event located like the
//!   locks); when several held units lose their load together (their reactions are then equal:
//!   the same force through the same lever 2 l), the acceleration LCP is degenerate and the same
//!   LCP one derivative higher (reaction rates against jerks) decides which leave;
//! * a unit reaching the stop while moving is stopped by a plastic impact (impulse LCP over the
//!   units on the stop), its energy counted as dissipated.
//!
//! The result: at release units 1..n-1 are held; 0.0519 s later, while the tip is still
//! deploying, its reaction has fallen enough that unit n-1 leaves the stop; from then on, each
//! time a unit locks, the held unit two places inboard of it leaves the stop. The Python reference decides degenerate releases differently (by trying every
//! candidate set a short time ahead) and agrees [`fold_stop_keeps_units_from_folding_past_90_degrees`,
//! tests/wing]. Without the stop, 5-unit lock times shift by up to 12 ms (0.55274, 0.45200,
//! 0.34773, 0.24317, 0.13765 s).
//!
//! ## 7. Integration
//!
//! Dormand-Prince 5(4) with FSAL, Hairer's 4th-order continuous extension, SciPy's step
//! controller (so step counts are comparable), default rtol = 1e-10, atol = 1e-12, max step
//! 10 ms. The trajectory is kept as one interpolating polynomial per step; sampling is a binary
//! search plus a polynomial per coordinate (well under a microsecond in release builds), exact at
//! events: segments end at event times and locked coordinates are exactly 0 afterwards, so a
//! unit's lock state flips exactly at its lock time (test `sampling_is_cheap`,
//! `lock_event_location_precision`). Benchmark: `tests/bench/wing/run.sh` (5 units, each model,
//! the crate against SciPy's solve_ivp with the same tolerances and events).
//!
//! ## 8. Span
//!
//! Rib spacing per unit from section 1; morphing segment length = sum of spacings; semi-span =
//! `geometry.fixed_inner_semi_span_m` + segment length; span ratio = semi-span / folded
//! semi-span; extension fraction = (segment - folded) / (expanded - folded). The default fixed
//! inner semi-span 0.28 m makes the five-unit wing's deployed span 2.00 m (Table 1, Figure 5):
//! 1.22 m folded, ratio 1.639. JSON `span_*_m` are tip-to-tip spans (both wings).
//!
//! ## 9. Defaults the paper does not give
//!
//! Masses, spring wire and coils, crease stiffness and length, snap-fit energy and the fixed
//! inner semi-span are named and reasoned in `config/wing.yaml` ([`crate::params::DEFAULT_YAML`]).
