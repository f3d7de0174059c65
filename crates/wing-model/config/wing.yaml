# Default parameters of the morphing-wing deployment models (crate morphwing_wing).
#
# SI units throughout (m, kg, s, rad, N, Pa, J). "paper" is Wu, Tong, Zhang, Zhao, "Design and
# Dynamic Analysis of a Spanwise Morphing Wing for Mars Exploration", Aerosp. Sci. Technol. (2024),
# doi:10.1016/j.ast.2024.109586. Values the paper does not give are marked ASSUMED, with the
# reasoning. A file passed with --config may give any subset of these fields; the rest keep the
# values below. This file must stay equal to WingParams::default() (a test checks it).

geometry:
  # paper 2.1: rib spacing 66 mm fully folded (rod angle 90 deg) ...
  rib_spacing_folded_m: 0.066
  # ... and 144 mm fully expanded (rod angle 0); the rod length follows from eq. (11):
  # l = (0.144 - 0.066) / 2 = 0.039 m.
  rib_spacing_expanded_m: 0.144
  # ASSUMED. Plane of symmetry to the root rib of the morphing segment (fuselage half-width and
  # fixed inner wing). Table 1 gives a 2.00 m span and Figure 5 a five-unit segment, so with five
  # units fully expanded the semi-span is 1.00 m: 1.00 - 5 x 0.144 = 0.28 m.
  fixed_inner_semi_span_m: 0.28
  # paper 3.1: the unit starts fully folded, theta(0) = 90 deg = pi/2 rad. Range (0, pi/2].
  release_angle_rad: 1.5707963267948966

unit:
  # ASSUMED. Moving rib m1 (eq. (9)) with what is fixed to it. A PLA rib of chord 144 mm (the
  # rib chord of paper 4.2), about 12 % thick, 3 mm thick and lightened to ~60 % of solid:
  # 0.68 x 0.0173 m x 0.144 m x 0.003 m x 1240 kg/m^3 x 0.6 = 3.8 g; plus three stainless axles
  # (3 mm x 10 mm, 0.56 g each) and three miniature bearings (~0.3 g each) of the rod joints and
  # the snap-fit deflection elements (~1.5 g): about 8 g; rounded up to 10 g for glue, fasteners
  # and the skin attached along the rib.
  moving_rib_mass_kg: 0.010
  # ASSUMED. One rotating rod m2 (eq. (10)-(15)): 39 mm PLA rod of 6 mm x 4 mm section
  # (0.94 cm^3 -> 1.2 g) with its share of the joint hardware: 1.5 g.
  rod_mass_kg: 0.0015
  spring:
    # ASSUMED: stainless spring wire AISI 302 (the bearings and axles are stainless steel, paper
    # 4.1); E = 193 GPa (Shigley's Mechanical Engineering Design, Table 10-5).
    youngs_modulus_pa: 1.93e+11
    # ASSUMED: d = 0.3 mm, D_m = 3.5 mm (coil over a 3 mm axle boss; spring index 11.7, within
    # the usual 4..12), N = 9 coils. Eq. (18): k1 = E d^4 / (64 D_m N) = 7.75e-4 N m/rad per
    # spring; the 90 deg pre-strain then gives 1.2 N mm per spring and a bending stress of about
    # 32 M / (pi d^3) = 460 MPa, well below the allowable bending stress of 0.3 mm 302 wire
    # (Shigley ch. 10: ultimate strength above 2000 MPa at this diameter).
    # These values make the single-unit deployment time 0.13 s, of the order of the paper's
    # 0.157 s (Figure 16/18).
    wire_diameter_m: 0.0003
    mean_coil_diameter_m: 0.0035
    active_coils: 9.0
  crease:
    # ASSUMED. Crease stiffness per unit length k of the PET skin creases (eq. (20)-(21)),
    # N m/(rad m) = N/rad. The paper treats the skin as light and soft (3.1: only its crease
    # energy counts); 1e-3 N/rad is the order of a scored thin polymer-film crease and makes the
    # skin 30 % of the unit's stiffness (7 k s = 1.0e-3 N m/rad against 3 k1 = 2.3e-3 N m/rad).
    stiffness_per_length_n_per_rad: 1.0e-3
    # ASSUMED. Crease length s: one chordwise crease across the 144 mm rib chord (paper 4.2).
    length_m: 0.144

lock:
  # paper 2.3: the snap-fit's energy absorption is at most 1.7 mJ (beam length L < 15.5 mm);
  # the chosen L = 16.5 mm, Y = 3.5 mm, alpha = 45 deg absorbs less (its value is only in
  # Figure 9(g)). 1.7 mJ is therefore the conservative requirement: a unit reaching theta = 0
  # with at least this kinetic energy is LOCKED, with less LOCK_FAILED. With the defaults every
  # unit of a five-unit wing locks in the nonlinear and coupled models (smallest lock energy
  # 2.76 mJ, coupled unit 2). The paper-chain abstraction gives its outboard latches only
  # 0.5-0.7 mJ, so there they fail (see the crate docs, section 3).
  energy_absorption_j: 1.7e-3

paper_chain:
  # paper 3.2 (Figure 18): one spring-slider first reaches x = 0 after 0.1570 s, a quarter
  # period, so k/m = (pi / (2 x 0.1570 s))^2 = 100.1 s^-2. (The paper's other printed times are
  # reproduced to four digits by k/m = 100 s^-2 exactly, i.e. 0.15708 s: see the crate docs.)
  single_unit_time_s: 0.1570
  # Equivalent mass m of one slider, kg. null derives it: the slider's spring energy at full
  # stroke (78 mm) equals the single unit's potential energy at release, (3 k1 + 7 k s) (pi/2)^2
  # (eq. (23)); with the defaults m = 27 g and k = 2.7 N/m.
  equivalent_mass_kg: null

simulation:
  # Dormand-Prince 5(4) tolerances: tight enough that energy is conserved to better than 1e-8
  # relative and lock times are located to far better than 1e-6 s.
  rtol: 1.0e-10
  atol: 1.0e-12
  # Largest step, s.
  max_step_s: 0.01
  # Stop after this simulated time even if units have not locked, s.
  max_time_s: 10.0
  # With --no-lock: keep integrating this long after the last unit first reaches equilibrium;
  # with locks: the flat stretch shown after the last lock in the CSV and the plot, s.
  free_run_tail_s: 0.1
  # CSV / plot sampling interval, s (event instants are added).
  output_interval_s: 0.001
  # Treat the fully folded state (90 deg, 66 mm) as a hard plastic stop (nonlinear, coupled).
  # In the coupled model the tip unit's expansion pushes its inboard neighbour towards folding;
  # without the stop that neighbour would fold past 90 deg, which the stacked ribs prevent.
  fold_stop: true
