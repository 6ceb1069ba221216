//! The run-level numbers the README and docs/ quote are those of the golden summaries (which
//! the golden test pins bit for bit to what the binary computes): a change of numbers that
//! leaves the text behind fails here. `scripts/readme-numbers` prints the same values.

use std::path::Path;

use serde_json::Value;

fn repo_text(path: &str) -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn golden(name: &str) -> Value {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden")
        .join(name);
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// `v` as the prose writes it: mantissa to one decimal and a superscript power of ten,
/// `1.5·10⁻⁹`.
fn prose(v: f64) -> String {
    let e = v.abs().log10().floor() as i32;
    let sup: String = e
        .to_string()
        .chars()
        .map(|c| match c {
            '-' => '⁻',
            d => ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'][d as usize - '0' as usize],
        })
        .collect();
    format!("{:.1}·10{sup}", v / 10f64.powi(e))
}

/// `text` says `quote`, whatever the line breaks and runs of spaces.
fn assert_quoted(text: &str, file: &str, quote: &str) {
    let flat = |s: &str| s.split_whitespace().collect::<Vec<_>>().join(" ");
    assert!(
        flat(text).contains(&flat(quote)),
        "{file} no longer says {quote:?}"
    );
}

#[test]
fn the_quick_start_quotes_the_golden_adaptive_neural_run() {
    let readme = repo_text("README.md");
    let s = golden("paper-adaptive-neural.json");
    let norm0 = s["norm"][0].as_f64().unwrap();
    let last = s["final_norm"].as_f64().unwrap();
    assert_quoted(
        &readme,
        "README.md",
        &format!("from {norm0:.2} to {} at T = 10", prose(last)),
    );
    let m: Vec<String> = s["m_hat_final"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| format!("{:.4}", v.as_f64().unwrap()))
        .collect();
    assert_quoted(&readme, "README.md", &format!("m̂(T) = ({})", m.join(", ")));
    let exact = golden("paper-exact.json")["norm"][0].as_f64().unwrap();
    assert_quoted(&readme, "README.md", &format!("{exact:.2} for `exact`"));
}

#[test]
fn the_accuracy_table_quotes_the_golden_table() {
    let page = repo_text("docs/neural-operator.md");
    for row in golden("table.json").as_array().unwrap() {
        let f = |k: &str| row[k].as_f64().unwrap();
        let quote = format!(
            "| {} | {} | {:.2e} | {:.2e} | {} of {} checks |",
            f("dx"),
            row["n"],
            f("kernel_error_mean"),
            f("kernel_error_integral"),
            row["guard_fallbacks"],
            row["guard_checks"]
        );
        assert_quoted(&page, "docs/neural-operator.md", &quote);
    }
}
