//! The physical domain of the nonlinear plants: an initial state outside it or outside the
//! regime of the boundary conditions is refused at setup, an outlet flow no road can carry is
//! refused, and a run that leaves the domain stops with an error naming the quantity instead
//! of going on with an unphysical state.

use backstep::nonlinear::{Actuation, Arz, BalanceLaw, Model, NonlinearPlant, SaintVenant};
use backstep::sim::{PlantState, Stepper};
use backstep::Error;

/// The traffic preset (Yu & Krstić): ρ* = 0.12 veh/m, v* = 10 m/s, ρ_m = 0.16 veh/m.
fn road() -> Arz {
    Arz::default().check().unwrap()
}

/// The preset road from the wave ρ*(1 + a sin(3πx/L)) on 200 cells, read on N = 50, dt = 0.25 s.
fn road_plant(a: f64, n: usize) -> backstep::Result<NonlinearPlant<Arz>> {
    plant_on(road(), a, n)
}

fn plant_on(arz: Arz, a: f64, n: usize) -> backstep::Result<NonlinearPlant<Arz>> {
    let wave = move |x: f64| arz.perturbed(x, a * (3.0 * std::f64::consts::PI * x / 500.0).sin());
    NonlinearPlant::new(arz, 200, n, 0.25, wave, Actuation::Continuous, usize::MAX)
}

fn zero_state(n: usize) -> PlantState {
    PlantState {
        psi: vec![0.0; n + 1],
        phi: vec![0.0; n + 1],
    }
}

#[test]
fn the_road_names_a_density_above_jam_and_a_negative_speed() {
    let arz = road();
    assert_eq!(arz.outside_domain(arz.state(0.12, 10.0)), None);
    assert_eq!(arz.outside_domain(arz.state(0.16, 0.0)), None); // a standing jam
    let jam = arz.outside_domain(arz.state(0.558, 1.0)).unwrap();
    assert!(
        jam.contains("density ρ = 0.558000 veh/m is above the jam density ρ_m = 0.16"),
        "{jam}"
    );
    let back = arz.outside_domain(arz.state(0.1, -2.0)).unwrap();
    assert!(
        back.contains("speed v = -2.000000 m/s is negative"),
        "{back}"
    );
    assert!(arz
        .outside_domain([0.0, 0.0])
        .unwrap()
        .contains("not positive"));
    assert!(arz
        .outside_domain([f64::NAN, 0.0])
        .unwrap()
        .contains("not finite"));
}

#[test]
fn a_negative_outlet_flow_is_refused_with_its_name() {
    let arz = road();
    let e = arz
        .prescribed(
            backstep::nonlinear::Side::Right,
            arz.state(0.12, 10.0),
            -5.0,
        )
        .unwrap_err();
    assert!(
        e.to_string()
            .starts_with("invalid parameter outlet flow = -5: must be at least 0 veh/s"),
        "{e}"
    );
    // A closed outlet (a red light) is a flow the road can take: the ghost stands still.
    let ghost = arz
        .prescribed(backstep::nonlinear::Side::Right, arz.state(0.12, 10.0), 0.0)
        .unwrap();
    assert!(arz.velocity(ghost).abs() < 1e-12 && ghost[0] <= arz.rho_m * (1.0 + 1e-12));
}

#[test]
fn a_road_closed_at_the_outlet_stops_at_jam_density_with_the_quantity_named() {
    // The outlet closed and the inflow q* still held at x = 0: the jam reaches the inlet,
    // where no state carries q* into a standing queue. The run must stop there, naming the
    // density, not go on above the jam density with v < 0.
    let mut plant = road_plant(0.0, 50).unwrap();
    plant.hold(0.0);
    let mut state = zero_state(50);
    let mut failure = None;
    for k in 0..2000 {
        if let Err(e) = plant.advance(&mut state, 0.0) {
            failure = Some((k, e));
            break;
        }
        let cells = plant.solver().cells_state();
        assert!(cells
            .iter()
            .all(|c| plant.model().outside_domain(*c).is_none()));
    }
    let (k, e) = failure.expect("a closed road cannot take the inflow for 500 s");
    let text = e.to_string();
    assert!(matches!(e, Error::Diverged { .. }), "{text}");
    assert!(
        text.contains("the state left the physical domain in cell"),
        "{text}"
    );
    assert!(
        text.contains("jam density") || text.contains("speed v"),
        "{text}"
    );
    // The queue grows from the outlet at about |v − γp| ≈ 20 m/s: not within the first 10 s.
    assert!(k > 40, "stopped after {k} steps: {text}");
}

#[test]
fn an_initial_wave_outside_the_congested_regime_is_refused_at_setup() {
    assert!(road_plant(0.3, 50).is_ok());
    // Above |a| = 1/3 the preset's wave tops the jam density: outside the domain.
    let text = road_plant(0.34, 50).unwrap_err().to_string();
    assert!(text.contains("is above the jam density"), "{text}");
    // ρ* = 0.09 veh/m (v* = 17.5 m/s, q* = 1.575 veh/s) is congested, but the trough of a 20 %
    // wave, ρ = 0.072 veh/m at q*, runs at v = 21.9 m/s > γp(ρ) = 18 m/s: free flow.
    let light = Arz {
        rho_star: 0.09,
        ..road()
    };
    assert!(plant_on(light, 0.05, 50).is_ok());
    let e = plant_on(light, 0.2, 50).unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, Error::InitialState { .. }), "{text}");
    assert!(text.contains("is not congested traffic"), "{text}");
    assert!(text.contains("a smaller amplitude"), "{text}");
}

#[test]
fn a_channel_wave_that_turns_supercritical_is_refused_at_setup() {
    let sv = SaintVenant::default().check().unwrap();
    let plant = |a: f64| {
        let wave =
            move |x: f64| sv.perturbed(x, a * (3.0 * std::f64::consts::PI * x / 2000.0).sin());
        NonlinearPlant::new(sv, 200, 50, 1.0, wave, Actuation::Continuous, usize::MAX)
    };
    assert!(plant(0.1).is_ok());
    // The trough of a 90 % wave is 0.2 m deep at 3.54 m²/s: V ≈ 18 m/s, Froude number ≈ 13.
    let text = plant(0.9).unwrap_err().to_string();
    assert!(text.starts_with("the initial state at x = "), "{text}");
    assert!(text.contains("is supercritical (Froude number"), "{text}");
    // A dry cell is a state of the solver, not of the controlled channel.
    assert_eq!(sv.outside_domain([0.0, 0.0]), None);
    assert!(sv.outside_regime([0.0, 0.0]).unwrap().contains("dry"));
    assert!(sv
        .outside_domain([-0.1, 0.0])
        .unwrap()
        .contains("depth H = -0.100000 m is negative"));
}

#[test]
fn a_loop_grid_of_fewer_than_four_intervals_is_refused() {
    let text = road_plant(0.1, 2).unwrap_err().to_string();
    assert_eq!(
        text,
        "invalid grid size n = 2: a nonlinear plant is read on at least 4 intervals of the loop's grid"
    );
    assert!(road_plant(0.1, 4).is_ok());
}

#[test]
fn holding_the_outlet_value_implies_the_reflection_of_its_characteristics() {
    // The road: a flow ρv held at q* and w = v + p(ρ) carried out of the road give
    // ρ* δv + v* δρ = 0 and δw = δv + p'(ρ*) δρ, so δv/δw = v*/(v* − ρ* p'(ρ*)), with
    // ψ = δw/v* and φ = δv/v*.
    for gamma in [1.0, 2.0] {
        let arz = Arz {
            gamma,
            ..Arz::default()
        }
        .check()
        .unwrap();
        let (rho, v) = (arz.rho_star, arz.v_star());
        let dp = gamma * arz.p(rho) / rho;
        let want = v / (v - rho * dp);
        let got = arz.implied_reflection().unwrap();
        // To the root finder's tolerance in the congested density (2·10⁻⁶ at γ = 2).
        assert!(
            (got - want).abs() < 1e-5 * want.abs(),
            "γ = {gamma}: {got} against {want}"
        );
    }
    // The preset: ρ* p'(ρ*) = 30 m/s against v* = 10 m/s.
    assert!((road().implied_reflection().unwrap() + 0.5).abs() < 1e-6);
    // The gate: a discharge HV held and R₊ = V + 2√(gH) carried out give
    // δR₋/δR₊ = −(1 + Fr)/(1 − Fr) at the gate's Froude number (ψ, φ = δR₊, δR₋ over one scale).
    let sv = SaintVenant::default().check().unwrap();
    let fr = sv.froude(sv.equilibrium(sv.length())[0]);
    let want = -(1.0 + fr) / (1.0 - fr);
    let got = sv.implied_reflection().unwrap();
    assert!(
        (got - want).abs() < 1e-6 * want.abs(),
        "{got} against {want} (Fr = {fr})"
    );
}
