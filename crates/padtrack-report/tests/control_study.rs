//! The section 5 study drawn: six well-formed SVG figures (parsed back by
//! roxmltree) under the names docs/control.md links, and the J_n table as
//! committed in docs/control/jn-table.md (so the docs stay what the code
//! computes).
#![allow(clippy::expect_used, clippy::unwrap_used)] // test code

use padtrack_control::study::paper_study;
use padtrack_report::figures::{jn_table_markdown, paper_figures};

#[test]
fn the_study_draws_six_named_figures() {
    let study = paper_study().unwrap();
    let figures = paper_figures(&study).unwrap();
    let names: Vec<&str> = figures.iter().map(|f| f.file_name).collect();
    assert_eq!(
        names,
        [
            "mismatch-case-one.svg",
            "mismatch-case-two.svg",
            "k3-comparison.svg",
            "energy.svg",
            "bifurcation.svg",
            "stable-zone.svg",
        ]
    );
    for figure in &figures {
        let doc = roxmltree::Document::parse(&figure.svg).expect(figure.file_name);
        assert_eq!(doc.root_element().tag_name().name(), "svg");
        let texts: String = doc
            .descendants()
            .filter_map(|n| n.text())
            .collect::<Vec<_>>()
            .join("\n");
        let must = match figure.file_name {
            "mismatch-case-one.svg" => "K3 = 18.8",
            "mismatch-case-two.svg" => "φ equilibrium 2.3934 rad",
            "k3-comparison.svg" => "K3 = 22.3",
            "energy.svg" => "J_n",
            "bifurcation.svg" => "c1 = 2.301669",
            _ => "K3 = K1 + c1 K2 (fast)",
        };
        assert!(texts.contains(must), "{}: no `{must}`", figure.file_name);
    }
}

#[test]
fn the_jn_table_is_the_committed_one() {
    let committed = include_str!("../../../docs/control/jn-table.md");
    let table = jn_table_markdown(&paper_study().unwrap());
    assert_eq!(table, committed);
    assert!(table.contains("| 20 | 0.000 | yes | 4.620 |"), "{table}");
}
