use super::*;

/// Max error at t = T of the manufactured solution u = e^{−t} cos(2x) + sin(3(x − ct)),
/// source s = u_t + c u_x = −e^{−t} cos(2x) − 2c e^{−t} sin(2x), exact inflow data.
fn manufactured_error(speed: f64, n: usize, dt: f64, scheme: Scheme) -> f64 {
    let exact = |x: f64, t: f64| (-t).exp() * (2.0 * x).cos() + (3.0 * (x - speed * t)).sin();
    let source =
        |x: f64, t: f64| -(-t).exp() * (2.0 * x).cos() - 2.0 * speed * (-t).exp() * (2.0 * x).sin();
    let adv = Advection::new(speed, n, dt, scheme).unwrap();
    let xb = if speed > 0.0 { 0.0 } else { 1.0 };
    let x: Vec<f64> = (0..=n).map(|j| j as f64 / n as f64).collect();
    let mut u: Vec<f64> = x.iter().map(|&x| exact(x, 0.0)).collect();
    let mut out = vec![0.0; n + 1];
    let steps = (0.5 / dt).round() as usize;
    for k in 0..steps {
        let (t0, t1) = (k as f64 * dt, (k + 1) as f64 * dt);
        let s0: Vec<f64> = x.iter().map(|&x| source(x, t0)).collect();
        let s1: Vec<f64> = x.iter().map(|&x| source(x, t1)).collect();
        adv.step(&u, &s0, &s1, exact(xb, t0), exact(xb, t1), &mut out);
        std::mem::swap(&mut u, &mut out);
    }
    let t = steps as f64 * dt;
    x.iter()
        .zip(&u)
        .map(|(&x, &v)| (v - exact(x, t)).abs())
        .fold(0.0, f64::max)
}

#[test]
fn characteristic_scheme_is_second_order_with_sources_for_both_directions_and_any_cfl() {
    for speed in [1.0, -1.3, 0.4] {
        // CFL 0.25 (the paper's dx = 0.02, dt = 0.005) and CFL 2.5.
        for cfl in [0.25, 2.5] {
            let e: Vec<f64> = [25, 50, 100]
                .iter()
                .map(|&n| {
                    manufactured_error(
                        speed,
                        n,
                        cfl / (n as f64 * speed.abs()),
                        Scheme::Characteristic,
                    )
                })
                .collect();
            let order = (e[1] / e[2]).log2();
            eprintln!(
                "c = {speed}, CFL {cfl}: errors {:.2e} {:.2e} {:.2e}, order {order:.2}",
                e[0], e[1], e[2]
            );
            assert!(order > 1.8, "order {order}");
            let dt = cfl / (100.0 * speed.abs());
            assert!(e[2] < 2.0 * dt * dt, "error {} at dt = {dt}", e[2]);
        }
    }
}

#[test]
fn upwind_scheme_is_first_order_and_rejects_cfl_above_one() {
    let e: Vec<f64> = [50, 100, 200]
        .iter()
        .map(|&n| manufactured_error(1.0, n, 0.5 / n as f64, Scheme::Upwind))
        .collect();
    let order = (e[1] / e[2]).log2();
    eprintln!("upwind errors {e:.2?}, order {order:.2}");
    assert!((0.8..1.3).contains(&order));
    let err = Advection::new(-2.0, 50, 0.02, Scheme::Upwind).unwrap_err();
    assert!(matches!(err, Error::UnstableTimeStep { .. }), "{err}");
    assert!(err.to_string().contains("CFL number 2.0000"));
}

#[test]
fn characteristic_scheme_translates_cubics_exactly() {
    let n = 20;
    let adv = Advection::new(0.7, n, 0.013, Scheme::Characteristic).unwrap();
    let f = |x: f64| 1.0 + x - 2.0 * x * x + 0.5 * x * x * x;
    let u: Vec<f64> = (0..=n).map(|j| f(j as f64 / n as f64)).collect();
    let z = vec![0.0; n + 1];
    let mut out = vec![0.0; n + 1];
    adv.step(&u, &z, &z, f(-0.7 * 0.013), f(0.0 - 0.0), &mut out);
    for j in 1..=n {
        let x = j as f64 / n as f64;
        if x >= 0.7 * 0.013 {
            assert!((out[j] - f(x - 0.7 * 0.013)).abs() < 1e-13, "j = {j}");
        }
    }
}

/// Max error at t = 0.5 of u = sin(2x − 3t) + x e^{−t} for u_t + c(x) u_x = s with
/// |c| = 1 + 0.5x (travel time 2 ln(1 + x/2)), rightwards or leftwards, exact inflow data.
fn varying_error(rightwards: bool, n: usize, dt: f64, scheme: Scheme) -> f64 {
    let sign = if rightwards { 1.0 } else { -1.0 };
    let c = |x: f64| sign * (1.0 + 0.5 * x);
    let exact = |x: f64, t: f64| (2.0 * x - 3.0 * t).sin() + x * (-t).exp();
    let source = |x: f64, t: f64| {
        -3.0 * (2.0 * x - 3.0 * t).cos() - x * (-t).exp()
            + c(x) * (2.0 * (2.0 * x - 3.0 * t).cos() + (-t).exp())
    };
    let x: Vec<f64> = (0..=n).map(|j| j as f64 / n as f64).collect();
    let speeds: Vec<f64> = x.iter().map(|&x| c(x).abs()).collect();
    let travel: Vec<f64> = x.iter().map(|&x| 2.0 * (1.0 + 0.5 * x).ln()).collect();
    let adv = Advection::varying(&speeds, &travel, rightwards, dt, scheme).unwrap();
    let xb = if rightwards { 0.0 } else { 1.0 };
    let mut u: Vec<f64> = x.iter().map(|&x| exact(x, 0.0)).collect();
    let mut out = vec![0.0; n + 1];
    let steps = (0.5 / dt).round() as usize;
    for k in 0..steps {
        let (t0, t1) = (k as f64 * dt, (k + 1) as f64 * dt);
        let s0: Vec<f64> = x.iter().map(|&x| source(x, t0)).collect();
        let s1: Vec<f64> = x.iter().map(|&x| source(x, t1)).collect();
        adv.step(&u, &s0, &s1, exact(xb, t0), exact(xb, t1), &mut out);
        std::mem::swap(&mut u, &mut out);
    }
    let t = steps as f64 * dt;
    x.iter()
        .zip(&u)
        .map(|(&x, &v)| (v - exact(x, t)).abs())
        .fold(0.0, f64::max)
}

#[test]
fn schemes_keep_their_order_when_the_speed_varies_in_x() {
    for rightwards in [true, false] {
        for cfl in [0.25, 2.5] {
            let e: Vec<f64> = [25, 50, 100]
                .iter()
                .map(|&n| {
                    varying_error(
                        rightwards,
                        n,
                        cfl / (1.5 * n as f64),
                        Scheme::Characteristic,
                    )
                })
                .collect();
            let order = (e[1] / e[2]).log2();
            eprintln!("varying c, rightwards {rightwards}, CFL {cfl}: errors {:.2e} {:.2e} {:.2e}, order {order:.2}", e[0], e[1], e[2]);
            assert!(order > 1.8, "order {order}");
        }
        let e: Vec<f64> = [50, 100, 200]
            .iter()
            .map(|&n| varying_error(rightwards, n, 0.5 / (1.5 * n as f64), Scheme::Upwind))
            .collect();
        let order = (e[1] / e[2]).log2();
        assert!((0.8..1.3).contains(&order), "upwind order {order}");
    }
    // The upwind CFL limit is the largest speed's: 1.5 · dt · N = 1.2 passes for c(0) = 1.
    let speeds: Vec<f64> = (0..=40).map(|j| 1.0 + 0.5 * j as f64 / 40.0).collect();
    let travel: Vec<f64> = (0..=40)
        .map(|j| 2.0 * (1.0 + 0.25 * j as f64 / 40.0).ln())
        .collect();
    let err = Advection::varying(&speeds, &travel, true, 0.02, Scheme::Upwind).unwrap_err();
    assert!(err.to_string().contains("CFL number 1.2000"), "{err}");
}

/// The shifted stretch (the vectorised loop) covers every point but the few next to the ends
/// for a constant speed, in both directions and at CFL numbers above and below one, and gives
/// the per-point loop's values bit for bit; with a varying speed it covers what it can.
#[test]
fn the_shifted_stretch_gives_the_per_point_loop_bit_for_bit() {
    let n = 200;
    let x: Vec<f64> = (0..=n).map(|j| j as f64 / n as f64).collect();
    let u: Vec<f64> = x.iter().map(|x| (7.0 * x).sin() + x * x).collect();
    let s0: Vec<f64> = x.iter().map(|x| (3.0 * x).cos()).collect();
    let s1: Vec<f64> = x.iter().map(|x| (3.0 * x).cos() - 0.1 * x).collect();
    let speeds: Vec<f64> = x.iter().map(|x| 1.0 + 0.5 * x).collect();
    // T(x) = ∫₀ˣ dy/(1 + y/2) = 2 ln(1 + x/2).
    let travel: Vec<f64> = x.iter().map(|x| 2.0 * (0.5 * x).ln_1p()).collect();
    let mut cases = Vec::new();
    for (speed, dt) in [
        (1.0, 0.3 / n as f64),
        (-1.7, 0.45 / n as f64),
        (2.0, 3.3 / n as f64),
        (-1.0, 2.5 / n as f64),
    ] {
        cases.push((
            Advection::new(speed, n, dt, Scheme::Characteristic).unwrap(),
            true,
        ));
    }
    for rightwards in [true, false] {
        let adv = Advection::varying(
            &speeds,
            &travel,
            rightwards,
            0.4 / n as f64,
            Scheme::Characteristic,
        )
        .unwrap();
        cases.push((adv, false));
    }
    for (adv, constant) in cases {
        let covered = adv.shifted.as_ref().map_or(0, |r| r.range().len());
        if constant {
            assert!(covered >= n + 1 - 12, "{covered} of {}", n + 1);
        }
        let mut fast = vec![0.0; n + 1];
        adv.step(&u, &s0, &s1, 0.3, -0.2, &mut fast);
        let per_point = Advection {
            shifted: None,
            ..adv.clone()
        };
        let mut slow = vec![0.0; n + 1];
        per_point.step(&u, &s0, &s1, 0.3, -0.2, &mut slow);
        assert_eq!(fast, slow);
    }
}

/// Heun's predictor and corrector from the kept values at the feet, and the fused step of
/// two states with sources and one without, give [`Advection::step`]'s bits (signed zeros
/// included) for constant and varying speeds, both directions, CFL numbers below and above
/// one (feet through the inflow boundary), with and without the vectorised stretch.
#[test]
fn predict_correct_and_fused_steps_give_the_steps_bits() {
    let n = 120;
    let x: Vec<f64> = (0..=n).map(|j| j as f64 / n as f64).collect();
    // Signed zeros on two stretches, where the sign of a sum of zeros shows.
    let signed_zero = |j: usize, v: f64| match j {
        20..=30 => -0.0,
        31..=40 => 0.0,
        _ => v,
    };
    let u: Vec<f64> = x
        .iter()
        .enumerate()
        .map(|(j, x)| signed_zero(j, (7.0 * x).sin() + x * x))
        .collect();
    let s0: Vec<f64> = x
        .iter()
        .enumerate()
        .map(|(j, x)| signed_zero(j, (3.0 * x).cos()))
        .collect();
    let s1: Vec<f64> = x.iter().map(|x| (3.0 * x).cos() - 0.1 * x).collect();
    let speeds: Vec<f64> = x.iter().map(|x| 1.0 + 0.5 * x).collect();
    let travel: Vec<f64> = x.iter().map(|x| 2.0 * (0.5 * x).ln_1p()).collect();
    let mut cases = Vec::new();
    for (speed, cfl) in [(1.0, 0.3), (-1.7, 0.45), (2.0, 3.3), (-0.8, 2.5)] {
        cases.push(Advection::new(speed, n, cfl / n as f64, Scheme::Characteristic).unwrap());
    }
    for rightwards in [true, false] {
        for cfl in [0.4, 2.2] {
            let dt = cfl / n as f64;
            cases.push(
                Advection::varying(&speeds, &travel, rightwards, dt, Scheme::Characteristic)
                    .unwrap(),
            );
        }
    }
    let with_per_point: Vec<Advection> = cases
        .iter()
        .map(|a| Advection {
            shifted: None,
            ..a.clone()
        })
        .collect();
    cases.extend(with_per_point);
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let g = (0.3, -0.2);
    for adv in &cases {
        let mut want = vec![0.0; n + 1];
        let mut got = vec![0.0; n + 1];
        let mut feet = AtFeet::new(n);
        adv.step(&u, &s0, &s0, g.0, g.1, &mut want);
        adv.predict(&u, &s0, g, &mut got, &mut feet);
        assert_eq!(bits(&got), bits(&want), "predictor");
        adv.step(&u, &s0, &s1, g.0, g.1, &mut want);
        adv.correct(&feet, &s0, &s1, g, &mut got);
        assert_eq!(bits(&got), bits(&want), "corrector");
        fused_gives_three_steps_bits(adv, [&u, &s1, &s0], [&s0, &u, &s1]);
    }
    for speed in [0.9, -0.9] {
        let adv = Advection::new(speed, n, 0.8 / n as f64, Scheme::Upwind).unwrap();
        fused_gives_three_steps_bits(&adv, [&u, &s1, &s0], [&s0, &u, &s1]);
    }
}

/// [`Advection::step_fused`] of states `u[0]`, `u[1]` (sources `s[0]` → `s[1]` and `s[1]` →
/// `s[2]`, inflows 0) and `u[2]` (no source, inflow 0.7 → −0.4) gives three steps' bits.
fn fused_gives_three_steps_bits(adv: &Advection, u: [&[f64]; 3], s: [&[f64]; 3]) {
    let len = u[0].len();
    let zero = vec![0.0; len];
    let mut want: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; len]);
    adv.step(u[0], s[0], s[1], 0.0, 0.0, &mut want[0]);
    adv.step(u[1], s[1], s[2], 0.0, 0.0, &mut want[1]);
    adv.step(u[2], &zero, &zero, 0.7, -0.4, &mut want[2]);
    let [mut a, mut b, mut c] = std::array::from_fn(|_| vec![1.0; len]);
    let forced = |u_old, s_old, s_new, out| Forced {
        u_old,
        s_old,
        s_new,
        g: (0.0, 0.0),
        out,
    };
    adv.step_fused(
        [
            forced(u[0], s[0], s[1], &mut a),
            forced(u[1], s[1], s[2], &mut b),
        ],
        Unforced {
            u_old: u[2],
            g: (0.7, -0.4),
            out: &mut c,
        },
    );
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    for (got, want) in [a, b, c].iter().zip(&want) {
        assert_eq!(bits(got), bits(want), "fused");
    }
}

/// The internal steps of the characteristic scheme: as few as keep every foot a quarter cell or
/// more from the nodes, within CFL 2.5 and a travel of 0.005. The paper's grids at dt = 0.005
/// (CFL 0.25, 0.5, 1, 2, 2.5, 5), unequal speeds whose halves would land on a node, a long step
/// on a coarse grid, and the bound ⌈ν / ½⌉ it never exceeds.
#[test]
fn substeps_keep_every_foot_off_the_nodes() {
    let c = Scheme::Characteristic;
    let paper = |n| substeps(&[1.0, 1.0], n, 0.005, c);
    assert_eq!(
        [50, 100, 200, 400, 500, 1000].map(paper),
        [1, 1, 2, 3, 1, 2],
        "CFL 0.25, 0.5, 1, 2, 2.5, 5"
    );
    // λ = 1, μ = 2 at N = 1000: CFL 5 and 10; two steps put μ's feet on nodes (5), three take
    // it beyond CFL 2.5 (10/3), four do neither (1.25 and 2.5).
    assert_eq!(substeps(&[1.0, 2.0], 1000, 0.005, c), 4);
    // N = 50, dt = 0.05: CFL 2.5 in one step travels 0.05; the steps of CFL ½ remain (five).
    assert_eq!(substeps(&[1.0, 1.0], 50, 0.05, c), 5);
    // The sign of a speed does not matter; the upwind scheme always takes one step.
    assert_eq!(substeps(&[-1.0, 1.0], 1000, 0.005, c), 2);
    assert_eq!(substeps(&[1.0, 2.0], 100, 0.005, Scheme::Upwind), 1);
    for (speeds, n) in [([1.0, 1.0], 1000), ([1.5, 0.8], 777), ([3.0, 0.1], 400)] {
        for dt in [0.001, 0.0037, 0.005, 0.02] {
            let s = substeps(&speeds, n, dt, c);
            assert!(s <= substeps_varying(3.0, n, dt, c));
            for speed in speeds {
                let h = dt / s as f64;
                let nu = speed * h * n as f64;
                let f = nu - nu.floor();
                let apart = (0.25 - 1e-9..=0.75 + 1e-9).contains(&f);
                assert!(
                    nu <= 0.5 || (apart && nu <= 2.5 + 1e-9 && speed * h <= 0.005 + 1e-12),
                    "{nu}"
                );
            }
        }
    }
}
