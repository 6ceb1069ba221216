//! Operator data for a family of plants whose coefficients vary in x: θ drawn from the box,
//! kernels of m_i(x) = θ_i g_i(x); a model records the family and refuses another one.

use backstep::plant::{Coefficient, VaryingFamily};
use backstep::{Kernels, VaryingSolver};
use backstep_neural::config::ModelInfo;
use backstep_neural::{DatasetConfig, Error, KernelDataset};

fn expr(s: &str) -> Coefficient {
    Coefficient::Expression(s.into())
}

fn family() -> VaryingFamily {
    VaryingFamily {
        lambda: expr("1 + 0.5*x"),
        mu: expr("1 - 0.2*x"),
        q: 0.8,
        g: [expr("1 + x"), 1.0.into(), expr("cos(x)"), 1.0.into()],
    }
}

fn family_config() -> DatasetConfig {
    DatasetConfig {
        samples: 3,
        n: 8,
        lambda: 1.0,
        mu: 1.0,
        q: 0.8,
        family: Some(family()),
        ..DatasetConfig::default()
    }
}

#[test]
fn a_family_data_set_holds_the_varying_kernels_of_the_drawn_theta() {
    let config = family_config();
    let data = KernelDataset::generate(&config).unwrap();
    let p = data.points();
    let mut solver = VaryingSolver::new(family().grid(8).unwrap()).unwrap();
    for (s, theta) in data.m.iter().enumerate() {
        let mut k = Kernels::zeros(8);
        solver.kernels(theta, &mut k).unwrap();
        assert_eq!(&data.alpha[s * p..(s + 1) * p], &k.alpha[..]);
        assert_eq!(&data.beta[s * p..(s + 1) * p], &k.beta[..]);
    }
    let dir = std::env::temp_dir().join(format!("backstep-family-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("family.safetensors");
    data.save(&file).unwrap();
    let back = KernelDataset::load(&file).unwrap();
    assert_eq!(back.config.family, Some(family()));
    assert_eq!(back, data);
    let _ = std::fs::remove_dir_all(&dir);

    // λ, μ, q must be the family's values at x = 0.
    let wrong = DatasetConfig {
        mu: 0.9,
        ..family_config()
    };
    let e = wrong.check().unwrap_err().to_string();
    assert!(e.contains("family") && e.contains("x = 0"), "{e}");

    // A constant family written out is the constant data set.
    let constant = DatasetConfig {
        family: Some(VaryingFamily {
            lambda: 1.0.into(),
            mu: 1.0.into(),
            q: 1.0,
            g: std::array::from_fn(|_| 1.0.into()),
        }),
        q: 1.0,
        ..family_config()
    };
    let plain = DatasetConfig {
        family: None,
        ..constant.clone()
    };
    let (a, b) = (
        KernelDataset::generate(&constant).unwrap(),
        KernelDataset::generate(&plain).unwrap(),
    );
    assert_eq!(a.alpha, b.alpha);
}

#[test]
fn a_model_records_its_family_and_refuses_another() {
    let text = include_str!("../../../models/deeponet/config.json");
    let constant = ModelInfo::from_slice(text.as_bytes()).unwrap();
    constant.check_family(None).unwrap();
    let e = constant.check_family(Some(&family())).unwrap_err();
    assert!(matches!(e, Error::FamilyMismatch { .. }), "{e}");
    assert!(
        e.to_string().contains("trained for constant coefficients"),
        "{e}"
    );

    let mut varying = constant.clone();
    varying.dataset = family_config();
    let json = serde_json::to_vec(&varying).unwrap();
    let back = ModelInfo::from_slice(&json).unwrap();
    assert_eq!(back.dataset.family, Some(family()));
    back.check_family(Some(&family())).unwrap();
    let mut other = family();
    other.g[2] = expr("sin(x)");
    let e = back.check_family(Some(&other)).unwrap_err().to_string();
    assert!(e.contains("cos(x)") && e.contains("sin(x)"), "{e}");
    assert!(back.check_family(None).is_err());
}
