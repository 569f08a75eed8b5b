//! The shape of the code: no source file imports one that imports it back, and the
//! binary stays a thin layer over the library.
//!
//! A file's imports are the `crate::`, `super::` and `self::` paths in its code
//! (comments and unit-test modules aside; a macro path too), each resolved to the file of
//! the longest module prefix that exists.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The module path of a file under `src/` (`src/a/mod.rs` and `src/a.rs` are `a`).
fn module_of(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let mut parts: Vec<String> = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if matches!(parts.last().map(String::as_str), Some("mod" | "lib")) {
        parts.pop();
    }
    parts
}

/// The code of a file without comments and without its inline unit-test module
/// (`#[cfg(test)] mod tests { .. }`, the last item of a file by convention).
fn code(text: &str) -> String {
    let text = match text.find("#[cfg(test)]\nmod tests {") {
        Some(i) => &text[..i],
        None => text,
    };
    text.lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The child modules a file declares (`mod x;`, `pub mod x;`).
fn children(code: &str) -> Vec<String> {
    code.lines()
        .filter_map(|l| {
            let l = l.trim();
            let l = l.strip_prefix("pub ").unwrap_or(l);
            let l = l.strip_prefix("pub(crate) ").unwrap_or(l);
            l.strip_prefix("mod ")?
                .strip_suffix(';')
                .map(|m| m.trim().to_string())
        })
        .collect()
}

/// The paths `crate::a::b`, `super::x`, `self::y` in `code`, and `use child::..` of a
/// declared child module (as `self::child::..`), macro paths (`crate::m!`) too; not
/// `$crate` paths.
fn paths(code: &str) -> Vec<Vec<String>> {
    let bytes = code.as_bytes();
    let mut out = Vec::new();
    for child in children(code) {
        for l in code.lines() {
            let l = l.trim();
            let l = l.strip_prefix("pub ").unwrap_or(l);
            if let Some(rest) = l.strip_prefix(&format!("use {child}::")) {
                let mut p = vec!["self".to_string(), child.clone()];
                p.extend(
                    rest.split(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':'))
                        .next()
                        .unwrap_or("")
                        .split("::")
                        .filter(|s| !s.is_empty())
                        .map(String::from),
                );
                out.push(p);
            }
        }
    }
    for start in ["crate::", "super::", "self::"] {
        let mut from = 0;
        while let Some(i) = code[from..].find(start) {
            let at = from + i;
            from = at + start.len();
            let before = if at == 0 { b' ' } else { bytes[at - 1] };
            if before.is_ascii_alphanumeric() || before == b'_' || before == b'$' {
                continue;
            }
            let mut end = at;
            while end < bytes.len()
                && (bytes[end].is_ascii_alphanumeric() || bytes[end] == b'_' || bytes[end] == b':')
            {
                end += 1;
            }
            out.push(
                code[at..end]
                    .split("::")
                    .filter(|s| !s.is_empty())
                    .map(String::from)
                    .collect(),
            );
        }
    }
    out
}

fn resolve(
    here: &[String],
    path: &[String],
    modules: &BTreeMap<Vec<String>, PathBuf>,
    externals: &BTreeSet<Vec<String>>,
) -> Option<PathBuf> {
    let mut base: Vec<String> = Vec::new();
    let mut rest = path;
    match rest.first().map(String::as_str) {
        Some("crate") => rest = &rest[1..],
        Some("self") => {
            base = here.to_vec();
            rest = &rest[1..];
        }
        Some("super") => {
            base = here.to_vec();
            while rest.first().map(String::as_str) == Some("super") {
                base.pop();
                rest = &rest[1..];
            }
        }
        _ => return None,
    }
    let mut best = None;
    for i in 0..=rest.len() {
        let mut m = base.clone();
        m.extend(rest[..i].iter().cloned());
        // A name a module re-exports from the workspace's other crates is not a file
        // of this one: the path leaves the crate there.
        if i > 0 && externals.contains(&m) {
            return None;
        }
        if let Some(f) = modules.get(&m) {
            best = Some(f.clone());
        }
    }
    best
}

/// The module paths that a file re-exports from another crate of the workspace:
/// `pub use doie_base::persist;` in `src/lib.rs` makes `[persist]`, `pub use
/// doie_knownness as knownness;` in `src/explore/mod.rs` makes `[explore, knownness]`.
fn reexports(module: &[String], code: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    for l in code.lines() {
        let l = l.trim();
        let Some(rest) = l.strip_prefix("pub use doie_") else {
            continue;
        };
        let rest = rest.trim_end_matches(';');
        let name = match rest.split_once(" as ") {
            Some((_, alias)) => alias.trim().to_string(),
            None => rest.rsplit("::").next().unwrap_or("").to_string(),
        };
        if !name.is_empty() && !name.contains('{') {
            let mut m = module.to_vec();
            m.push(name);
            out.push(m);
        }
    }
    out
}

#[test]
fn no_file_imports_one_that_imports_it_back() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    check_crate(&root.join("src"), true);
    // The workspace's other crates keep the same rule among their own files.
    for c in ["crates/base/src", "crates/knownness/src", "crates/nn/src"] {
        check_crate(&root.join(c), false);
    }
}

/// The check over one crate's `src` folder; `app`: the application (its binary's
/// files left out, and the checker's own sanity checks on its known imports).
fn check_crate(src: &Path, app: bool) {
    let src = src.to_path_buf();
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    // The binary's files (its flags and its dispatch) are not library modules.
    files.retain(|f| {
        f.file_name()
            .is_some_and(|n| n != "main.rs" && n != "cli.rs")
    });
    let modules: BTreeMap<Vec<String>, PathBuf> = files
        .iter()
        .map(|f| (module_of(&src, f), f.clone()))
        .collect();
    let mut imports: BTreeMap<PathBuf, BTreeSet<PathBuf>> = BTreeMap::new();
    let externals: BTreeSet<Vec<String>> = files
        .iter()
        .flat_map(|f| {
            reexports(
                &module_of(&src, f),
                &code(&std::fs::read_to_string(f).unwrap()),
            )
        })
        .collect();
    // The checker sees the re-exports: `crate::persist` is `doie-base`'s.
    assert!(!app || externals.contains(&vec!["persist".to_string()]));
    for f in &files {
        let here = module_of(&src, f);
        let text = code(&std::fs::read_to_string(f).unwrap());
        let deps = paths(&text)
            .iter()
            .filter_map(|p| resolve(&here, p, &modules, &externals))
            .filter(|d| d != f)
            .collect();
        imports.insert(f.clone(), deps);
    }
    // The checker itself must see imports: the training loop imports the settings, and
    // a parent its child through a bare `use child::..`.
    if app {
        let train = src.join("experiment/train/mod.rs");
        assert!(imports[&train].contains(&src.join("experiment/settings/mod.rs")));
        let settings = src.join("experiment/settings/mod.rs");
        assert!(imports[&settings].contains(&src.join("experiment/settings/schema.rs")));
    } else {
        // An engine file's imports are seen too (the tree uses the block layout).
        let tree = src.join("tree/mod.rs");
        assert!(!tree.exists() || imports[&tree].contains(&src.join("block.rs")));
    }
    let mut loops = Vec::new();
    for (a, deps) in &imports {
        for b in deps {
            if a < b && imports.get(b).is_some_and(|d| d.contains(a)) {
                loops.push(format!("{} <-> {}", a.display(), b.display()));
            }
        }
    }
    assert!(loops.is_empty(), "files that import each other: {loops:#?}");
}

#[test]
fn the_binary_only_parses_and_dispatches() {
    let main = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/main.rs");
    let lines = std::fs::read_to_string(main).unwrap().lines().count();
    assert!(
        lines <= 300,
        "src/main.rs has {lines} lines; logic belongs in the library"
    );
}
