//! The implicit solve against a dense direct solve (nalgebra LU), on small
//! random systems, a stiff chain and a stiff cloth (issue 6).
//!
//! The filtered system of Baraff & Witkin: with the free degrees of freedom
//! `F` and the prescribed ones `C` (values `z`), the solution is
//! `Δv_C = z`, `A_FF Δv_F = b_F − A_FC z`. The dense reference builds
//! `A` from the same Jacobian blocks and solves that with LU; the iterative
//! solver must agree to 1e-10 (relative to the solution's size). A second
//! check goes through the integrator: one backward-Euler step from the
//! phase-space view equals the dense solution of
//! `(M − h D − h² K) Δv = h (f₀ + h K v₀)` on the free particles.
//!
//! The sparse direct solver (block `L D Lᵀ` / `L D U` after a fill-reducing
//! ordering) is held to the same 1e-10 against LU, under every ordering,
//! in both stiffness modes (symmetric and non-symmetric factorisations),
//! with fixed, plane- and line-constrained particles; on the 1,000-dof
//! stiff chain and a stiff cloth its fill is checked against what the
//! graph allows (none on a chain; less than the natural order on a cloth),
//! and backward Euler with it follows backward Euler with CG.

use nalgebra::{DMatrix, DVector};
use phasespace::prelude::*;
use phasespace::scenes::stiff::{self, StiffChain};
use phasespace::sim::constraint::{Angle, TriangleArea};
use phasespace::sim::force::Stiffness;
use phasespace::sim::linalg::{
    BlockSparse, DirectSolver, Filter, JacobianAssembly, Method, Ordering, Projection, Solver,
    SolverSettings, Strategy,
};

/// xorshift64*, the scenes' generator.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn uniform(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next()
    }
    fn vec(&mut self, s: f64) -> Vec3 {
        Vec3::new(
            self.uniform(-s, s),
            self.uniform(-s, s),
            self.uniform(-s, s),
        )
    }
}

/// A random network: `n` particles, springs (some compressed), two
/// behaviour-function forces with Hessians, drag, gravity; particle 0 fixed.
fn random_system(rng: &mut Rng, n: usize) -> ParticleSystem {
    let mut sys = ParticleSystem::new();
    for i in 0..n {
        let x = Vec3::new(i as f64 * 0.3, 0.0, 0.0) + rng.vec(0.1);
        sys.add_particle(rng.uniform(0.01, 2.0), x, rng.vec(1.0))
            .unwrap();
    }
    sys.fix(0).unwrap();
    for i in 0..n {
        for j in i + 1..n.min(i + 3) {
            let l = (sys.positions()[i] - sys.positions()[j]).norm();
            let rest = l * rng.uniform(0.7, 1.3);
            sys.add_force(DampedSpring::new(
                i,
                j,
                rest,
                rng.uniform(10.0, 1e4),
                rng.uniform(0.0, 5.0),
            ))
            .unwrap();
        }
    }
    sys.add_force(
        Angle {
            particles: [0, 1, 2],
            theta0: 2.5,
        }
        .spring(50.0, 0.5),
    )
    .unwrap();
    sys.add_force(
        TriangleArea {
            particles: [1, 2, 3],
            a0: 0.02,
        }
        .spring(300.0, 1.0),
    )
    .unwrap();
    sys.add_force(Drag::new(0.05)).unwrap();
    sys.add_force(Gravity::earth()).unwrap();
    sys
}

fn dense_vec(v: &[Vec3]) -> DVector<f64> {
    DVector::from_iterator(3 * v.len(), v.iter().flat_map(|p| p.iter().copied()))
}

/// The dense filtered solve: `Δv_C = z`, `A_FF Δv_F = b_F − A_FC z_C`.
fn dense_filtered(
    a: &DMatrix<f64>,
    s: &DMatrix<f64>,
    b: &DVector<f64>,
    z: &DVector<f64>,
) -> DVector<f64> {
    // Free directions: an orthonormal basis Q of range(S); constrained z_c = (I − S) z.
    let eig = nalgebra::SymmetricEigen::new(s.clone());
    let cols: Vec<_> = (0..s.nrows())
        .filter(|&k| eig.eigenvalues[k] > 0.5)
        .map(|k| eig.eigenvectors.column(k).into_owned())
        .collect();
    let q = DMatrix::from_columns(&cols);
    let zc = z - s * z;
    let reduced = q.transpose() * a * &q;
    let rhs = q.transpose() * (b - a * &zc);
    let y = reduced.lu().solve(&rhs).expect("non-singular");
    zc + q * y
}

fn max_rel(a: &DVector<f64>, b: &DVector<f64>) -> f64 {
    (a - b).amax() / b.amax().max(1e-300)
}

#[test]
fn filtered_cg_and_bicgstab_agree_with_dense_lu() {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    for trial in 0..20 {
        let n = 4 + trial % 5;
        let sys = random_system(&mut rng, n);
        let h = rng.uniform(1e-4, 1e-1);
        for (mode, method) in [
            (Stiffness::Definite, Method::ConjugateGradient),
            (Stiffness::Definite, Method::BiCgStab),
            (Stiffness::Exact, Method::BiCgStab),
        ] {
            let mut asm = JacobianAssembly::new();
            asm.begin(n);
            sys.add_force_jacobians(mode, &mut asm);
            asm.finish();
            let mut a = BlockSparse::default();
            a.combine(sys.masses(), -h, &asm.dfdv, -h * h, &asm.dfdx);
            let mut filter = Filter::free(n);
            filter.set(0, Projection::Fixed);
            filter.set(1, Projection::in_plane(&Vec3::new(0.0, 1.0, 0.3)));
            filter.set(2, Projection::along_line(&Vec3::new(1.0, -1.0, 0.5)));
            let b: Vec<Vec3> = (0..n).map(|_| rng.vec(1.0)).collect();
            let z: Vec<Vec3> = (0..n).map(|_| rng.vec(0.1)).collect();
            let mut x = vec![Vec3::zeros(); n];
            let mut solver = Solver::new(SolverSettings {
                tolerance: 1e-13,
                max_iterations: 10_000,
                ..SolverSettings::iterative(method)
            });
            let stats = solver.solve(&a, &filter, &b, &z, &mut x);
            assert!(
                stats.converged && !stats.direct,
                "trial {trial} {mode:?} {method:?}: {stats:?}"
            );
            let want = dense_filtered(
                &a.to_dense(),
                &filter.to_dense(),
                &dense_vec(&b),
                &dense_vec(&z),
            );
            let err = max_rel(&dense_vec(&x), &want);
            assert!(
                err < 1e-10,
                "trial {trial} {mode:?} {method:?}: error {err:e} ({} its)",
                stats.iterations
            );
        }
    }
}

#[test]
fn the_definite_system_is_symmetric_positive_definite_and_the_exact_one_is_not_always() {
    let mut rng = Rng(7);
    let mut exact_indefinite = 0;
    for _ in 0..20 {
        let sys = random_system(&mut rng, 6);
        for mode in [Stiffness::Definite, Stiffness::Exact] {
            let mut asm = JacobianAssembly::new();
            asm.begin(6);
            sys.add_force_jacobians(mode, &mut asm);
            asm.finish();
            let k = asm.dfdx.to_dense();
            let sym = (&k + k.transpose()) * 0.5;
            let top = nalgebra::SymmetricEigen::new(sym.clone()).eigenvalues.max();
            let scale = sym.amax();
            match mode {
                Stiffness::Definite => {
                    assert!((&k - k.transpose()).amax() <= 1e-12 * scale, "symmetric");
                    assert!(top <= 1e-9 * scale, "negative semi-definite: λmax = {top}");
                }
                Stiffness::Exact => exact_indefinite += usize::from(top > 1e-6 * scale),
            }
        }
    }
    assert!(
        exact_indefinite > 0,
        "compressed springs make the exact stiffness indefinite"
    );
}

#[test]
fn one_backward_euler_step_equals_the_dense_baraff_witkin_solve() {
    let mut rng = Rng(42);
    for trial in 0..10 {
        let n = 5;
        let mut sys = random_system(&mut rng, n);
        let h = rng.uniform(1e-3, 3e-2);
        // Dense reference at the committed state (particle 0 fixed: its rows
        // and columns drop out, its velocity stays zero).
        let mut asm = JacobianAssembly::new();
        asm.begin(n);
        sys.add_force_jacobians(Stiffness::Definite, &mut asm);
        asm.finish();
        sys.compute_forces().unwrap();
        let k = asm.dfdx.to_dense();
        let d = asm.dfdv.to_dense();
        let m = DMatrix::from_diagonal(&DVector::from_iterator(
            3 * n,
            sys.masses().iter().flat_map(|&m| [m; 3]),
        ));
        let v0 = dense_vec(sys.velocities());
        let x0 = dense_vec(sys.positions());
        let f0 = dense_vec(sys.force_accumulators());
        let a = &m - &d * h - &k * (h * h);
        let mut v0_free = v0.clone();
        v0_free.rows_mut(0, 3).fill(0.0);
        let b = (f0 + &k * &v0_free * h) * h;
        let free = 3..3 * n;
        let aff = a.view((3, 3), (3 * n - 3, 3 * n - 3)).into_owned();
        let dv = aff.lu().solve(&b.rows(3, 3 * n - 3).into_owned()).unwrap();
        let mut be = BackwardEuler::new();
        be.step(&mut sys, h).unwrap();
        let v1 = dense_vec(sys.velocities());
        let x1 = dense_vec(sys.positions());
        for (row, i) in free.clone().enumerate() {
            let want_v = v0[i] + dv[row];
            let want_x = x0[i] + h * want_v;
            let scale = v0.amax() + dv.amax();
            assert!(
                (v1[i] - want_v).abs() < 1e-10 * scale,
                "trial {trial} v[{i}]"
            );
            assert!(
                (x1[i] - want_x).abs() < 1e-10 * (x0.amax() + h * scale),
                "trial {trial} x[{i}]"
            );
        }
        assert_eq!(sys.velocities()[0], Vec3::zeros());
        assert!(be.stats().last.converged);
    }
}

/// `A = M − h D − h² K` of `sys` at its committed state.
fn implicit_matrix(sys: &ParticleSystem, mode: Stiffness, h: f64) -> BlockSparse {
    let mut asm = JacobianAssembly::new();
    asm.begin(sys.len());
    sys.add_force_jacobians(mode, &mut asm);
    asm.finish();
    let mut a = BlockSparse::default();
    a.combine(sys.masses(), -h, &asm.dfdv, -h * h, &asm.dfdx);
    a
}

/// The filter of a system's controlled particles.
fn controls_filter(sys: &ParticleSystem) -> Filter {
    let mut filter = Filter::free(sys.len());
    for (i, _) in sys.controls() {
        filter.set(i, Projection::Fixed);
    }
    filter
}

#[test]
fn the_direct_solver_agrees_with_dense_lu_under_every_ordering_and_filter() {
    let mut rng = Rng(0xD1EC_7501);
    for trial in 0..20 {
        let n = 4 + trial % 7;
        let sys = random_system(&mut rng, n);
        let h = rng.uniform(1e-4, 1e-1);
        for mode in [Stiffness::Definite, Stiffness::Exact] {
            let a = implicit_matrix(&sys, mode, h);
            let mut filter = Filter::free(n);
            filter.set(0, Projection::Fixed);
            filter.set(1, Projection::in_plane(&Vec3::new(0.0, 1.0, 0.3)));
            filter.set(2, Projection::along_line(&Vec3::new(1.0, -1.0, 0.5)));
            if n > 6 {
                filter.set(n - 1, Projection::Fixed);
            }
            let b: Vec<Vec3> = (0..n).map(|_| rng.vec(1.0)).collect();
            let z: Vec<Vec3> = (0..n).map(|_| rng.vec(0.1)).collect();
            let want = dense_filtered(
                &a.to_dense(),
                &filter.to_dense(),
                &dense_vec(&b),
                &dense_vec(&z),
            );
            for ordering in [
                Ordering::Natural,
                Ordering::MinimumDegree,
                Ordering::ReverseCuthillMcKee,
                Ordering::Auto,
            ] {
                // The factorisation alone (no refinement)…
                let mut direct = DirectSolver::new();
                direct.analyse(&a, &filter, ordering);
                direct.factor(&a, &filter).expect("regular pivots");
                assert_eq!(
                    direct.is_symmetric(),
                    mode == Stiffness::Definite,
                    "trial {trial} {mode:?}: damped springs make the exact system non-symmetric"
                );
                let mut x = vec![Vec3::zeros(); n];
                direct.solve(&a, &filter, &b, &z, &mut x);
                let err = max_rel(&dense_vec(&x), &want);
                assert!(
                    err < 1e-10,
                    "trial {trial} {mode:?} {ordering:?}: error {err:e}"
                );
                // …and through the solver, which refines to its tolerance.
                let mut solver = Solver::new(SolverSettings {
                    tolerance: 1e-13,
                    ordering,
                    ..SolverSettings::direct()
                });
                let mut x = vec![Vec3::zeros(); n];
                let stats = solver.solve(&a, &filter, &b, &z, &mut x);
                assert!(stats.direct && stats.converged, "trial {trial}: {stats:?}");
                let err = max_rel(&dense_vec(&x), &want);
                assert!(
                    err < 1e-10,
                    "trial {trial} {mode:?} {ordering:?}: error {err:e}"
                );
            }
        }
    }
}

/// The 1,000-dof stiff chain (ks = 1e6, m = 1e-3, h = 1e-2, κ ≈ 10⁸): no
/// fill, the automatic strategy picks the direct solve at once, and it
/// agrees with LU where CG needs hundreds of iterations.
#[test]
fn the_direct_solve_of_the_stiff_chain_agrees_with_dense_lu_without_fill() {
    let chain = StiffChain {
        free: 333,
        ..StiffChain::chain20()
    };
    let sys = chain.system().unwrap();
    let n = sys.len();
    let h = 1e-2;
    let a = implicit_matrix(&sys, Stiffness::Definite, h);
    let filter = controls_filter(&sys);
    let mut rng = Rng(3);
    let b: Vec<Vec3> = (0..n).map(|_| rng.vec(1e-3)).collect();
    let z = vec![Vec3::zeros(); n];
    let want = dense_filtered(
        &a.to_dense(),
        &filter.to_dense(),
        &dense_vec(&b),
        &dense_vec(&z),
    );
    let mut auto = Solver::new(SolverSettings::default());
    let mut x = vec![Vec3::zeros(); n];
    let st = auto.solve(&a, &filter, &b, &z, &mut x);
    assert!(st.direct && st.converged, "{st:?}");
    let err = max_rel(&dense_vec(&x), &want);
    assert!(err < 1e-10, "direct: error {err:e}");
    let work = auto.work();
    assert_eq!(
        work.factor_blocks,
        n - 2,
        "a chain of {n} with one anchor: tridiagonal L"
    );
    assert!(work.break_even < 5.0, "break-even {}", work.break_even);
    let mut cg = Solver::new(SolverSettings::iterative(Method::ConjugateGradient));
    let mut y = vec![Vec3::zeros(); n];
    let st = cg.solve(&a, &filter, &b, &z, &mut y);
    assert!(st.converged);
    assert!(
        st.iterations > 100,
        "CG needs many iterations here ({}), the reason for the direct solve",
        st.iterations
    );
    println!(
        "stiff chain, {n} particles: direct error {err:.2e}, break-even {:.1} iterations, CG {} iterations",
        work.break_even, st.iterations
    );
}

/// The stiff cloth (cloth-12, springs ×1000): minimum degree fills less
/// than the natural (row-by-row) order, the direct solve agrees with LU,
/// and the automatic strategy moves to it once it has seen CG's count.
#[test]
fn the_direct_solve_of_the_stiff_cloth_agrees_with_dense_lu_and_pays() {
    let sys = stiff::stiff_cloth(12).unwrap();
    let n = sys.len();
    let h = 1e-2;
    let a = implicit_matrix(&sys, Stiffness::Definite, h);
    let filter = controls_filter(&sys);
    let mut rng = Rng(11);
    let b: Vec<Vec3> = (0..n).map(|_| rng.vec(1e-2)).collect();
    let z = vec![Vec3::zeros(); n];
    let want = dense_filtered(
        &a.to_dense(),
        &filter.to_dense(),
        &dense_vec(&b),
        &dense_vec(&z),
    );
    let fill = |o: Ordering| {
        let mut d = DirectSolver::new();
        d.analyse(&a, &filter, o).blocks
    };
    let (natural, md, rcm) = (
        fill(Ordering::Natural),
        fill(Ordering::MinimumDegree),
        fill(Ordering::ReverseCuthillMcKee),
    );
    assert!(md < natural, "minimum degree {md} vs natural {natural}");
    println!("cloth-12 factor blocks: natural {natural}, RCM {rcm}, minimum degree {md}");
    for ordering in [Ordering::MinimumDegree, Ordering::ReverseCuthillMcKee] {
        let mut solver = Solver::new(SolverSettings {
            ordering,
            ..SolverSettings::direct()
        });
        let mut x = vec![Vec3::zeros(); n];
        let st = solver.solve(&a, &filter, &b, &z, &mut x);
        assert!(st.direct && st.converged, "{st:?}");
        let err = max_rel(&dense_vec(&x), &want);
        assert!(err < 1e-10, "{ordering:?}: error {err:e}");
    }
    // Auto: the first solves go to CG if the factorisation looks dearer
    // than the expected iterations; once CG's count exceeds the
    // break-even, the direct solve takes over.
    let mut auto = Solver::new(SolverSettings::default());
    let mut directs = 0;
    let mut last_direct = false;
    for _ in 0..6 {
        let mut x = vec![Vec3::zeros(); n];
        let st = auto.solve(&a, &filter, &b, &z, &mut x);
        assert!(st.converged);
        assert!(max_rel(&dense_vec(&x), &want) < 1e-8);
        directs += usize::from(st.direct);
        last_direct = st.direct;
    }
    let work = *auto.work();
    let mut cg = Solver::new(SolverSettings::iterative(Method::ConjugateGradient));
    let mut y = vec![Vec3::zeros(); n];
    let its = cg.solve(&a, &filter, &b, &z, &mut y).iterations;
    assert_eq!(
        last_direct,
        work.break_even < its as f64,
        "break-even {} vs CG {its}",
        work.break_even
    );
    assert!(last_direct, "the stiff cloth pays for the factorisation");
    assert!(directs >= 5, "{directs} direct solves of 6");
}

/// Backward Euler with the direct solve follows backward Euler with CG
/// (both solve the same systems to 1e-10) on the stiff chain, and uses no
/// Krylov iteration; chord Newton iterations reuse one factorisation per
/// step.
#[test]
fn backward_euler_with_the_direct_solve_follows_it_with_cg() {
    let chain = StiffChain {
        free: 100,
        ..StiffChain::chain20()
    };
    let h = 1e-3;
    let steps = 50;
    let run = |strategy: Strategy, newton: usize| {
        let mut sys = chain.system().unwrap();
        let mut settings = ImplicitSettings::new().with_newton(newton, 1e-7);
        settings.solver.strategy = strategy;
        settings.solver.max_iterations = 20_000;
        let mut be = BackwardEuler::with_settings(settings);
        be.run(&mut sys, h, steps).unwrap();
        (sys.positions().to_vec(), *be.stats())
    };
    let (xd, sd) = run(Strategy::Direct, 0);
    let (xi, si) = run(Strategy::Iterative, 0);
    let scale = chain.rest * chain.free as f64;
    let diff = xd
        .iter()
        .zip(&xi)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    assert!(diff < 1e-8 * scale, "positions differ by {diff:e}");
    assert_eq!(sd.direct_solves, steps as u64);
    assert_eq!(sd.linear_iterations, 0);
    assert_eq!(sd.solver.factorisations, steps as u64);
    assert_eq!(sd.solver.analyses, 1, "the pattern never changes");
    assert_eq!(si.direct_solves, 0);
    assert!(si.linear_iterations > 0);
    let (_, sn) = run(Strategy::Direct, 30);
    assert!(sn.newton_iterations > 0);
    assert_eq!(
        sn.solver.factorisations, steps as u64,
        "chord Newton reuses the step's factor"
    );
    assert_eq!(sn.direct_solves, sn.solves);
}
