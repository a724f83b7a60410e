//! The module graph flows one way: each top-level module of the library imports only modules
//! of a lower layer (test code excepted). A new module needs a row in `LAYERS`.

use std::collections::BTreeMap;
use std::path::Path;

/// Top-level modules, lowest layer first; a module may import only earlier ones.
const LAYERS: &[&str] = &[
    "error",
    "vec2",
    "cell",
    "state",
    "potential",
    "neighbor",
    "pair",
    "contacts",
    "force",
    "hessian",
    "system",
    "minimize",
    "observables",
    "protocol",
    "io",
    "run",
    "sweep",
    "analysis",
    "figures",
];

/// The `crate::<module>` paths that the non-test code of `text` names.
fn imports(text: &str) -> Vec<String> {
    let code = text.split("#[cfg(test)]").next().unwrap_or("");
    let mut out = Vec::new();
    for line in code.lines() {
        let line = line.split("//").next().unwrap_or("");
        let mut rest = line;
        while let Some(i) = rest.find("crate::") {
            rest = &rest[i + 7..];
            let name: String = rest
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            assert!(
                !name.is_empty(),
                "`crate::{{..}}` imports hide their module: {line}"
            );
            // `crate::Error` and `crate::Result` are the root's re-exports of `error`, and
            // `crate::with_potential!` and `crate::column!` are `potential`'s and `run`'s macros
            let upper = name.starts_with(|c: char| c.is_ascii_uppercase());
            out.push(match name.as_str() {
                _ if upper => "error".to_string(),
                "with_potential" => "potential".to_string(),
                "column" => "run".to_string(),
                _ => name,
            });
        }
    }
    out
}

fn walk(dir: &Path, top: Option<&str>, edges: &mut BTreeMap<String, Vec<(String, String)>>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_stem().unwrap().to_string_lossy().into_owned();
        let module = top.map(str::to_string).unwrap_or(name.clone());
        if p.is_dir() {
            walk(&p, Some(&module), edges);
        } else if p.extension().is_some_and(|x| x == "rs") {
            if top.is_none() && (name == "lib" || name == "main") {
                continue;
            }
            let text = std::fs::read_to_string(&p).unwrap();
            for to in imports(&text) {
                if to != module {
                    edges
                        .entry(module.clone())
                        .or_default()
                        .push((to, p.display().to_string()));
                }
            }
        }
    }
}

#[test]
fn every_module_imports_only_lower_layers() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut edges = BTreeMap::new();
    for e in std::fs::read_dir(&src).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_stem().unwrap().to_string_lossy().into_owned();
        // the binary's command line sits above everything
        if name == "cli" {
            continue;
        }
        if p.is_dir() {
            walk(&p, Some(&name), &mut edges);
        } else if name != "lib" && name != "main" {
            let text = std::fs::read_to_string(&p).unwrap();
            let v: &mut Vec<_> = edges.entry(name.clone()).or_default();
            v.extend(
                imports(&text)
                    .into_iter()
                    .filter(|t| *t != name)
                    .map(|t| (t, p.display().to_string())),
            );
        }
    }
    let rank = |m: &str| {
        LAYERS
            .iter()
            .position(|l| *l == m)
            .unwrap_or_else(|| panic!("module `{m}` has no layer in tests/it/layers.rs"))
    };
    let mut upward = Vec::new();
    for (from, tos) in &edges {
        for (to, file) in tos {
            if rank(to) >= rank(from) {
                upward.push(format!("{file}: `{from}` imports `crate::{to}`"));
            }
        }
    }
    upward.dedup();
    assert!(
        upward.is_empty(),
        "imports against the layers:\n{}",
        upward.join("\n")
    );
}

#[test]
fn the_scanner_sees_imports_and_skips_tests_and_comments() {
    let t = "use crate::run::x;\n// crate::figures\nfn f() { crate::io::y(); }\n#[cfg(test)]\nuse crate::sweep;";
    assert_eq!(imports(t), ["run", "io"]);
}
