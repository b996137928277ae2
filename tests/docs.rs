//! The manual against the code: every scene field the parser accepts is in `docs/scenes.md` (and
//! every field that page lists is accepted), every quantity and attribute name a profile accepts
//! is in `docs/profiles.md`, and every flag each subcommand's `--help` lists is in that
//! subcommand's section of `docs/cli.md`. The lists come from the code: the scene parser's own
//! "expected one of" answer for an unknown key in each table, `Quantity::NAME` and
//! `Attribute::NAME`, and the binary's `--help`.

mod common;

use std::collections::BTreeSet;
use std::path::Path;

use shadecheck::roles::{Attribute, Quantity};
use shadecheck::scene::Scene;

fn doc(name: &str) -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("docs")
        .join(name);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The backticked words after "expected one of" (or "expected") in a parser message.
fn expected_fields(message: &str) -> Vec<String> {
    let tail = message
        .split_once("expected one of")
        .or_else(|| message.split_once("expected"))
        .unwrap_or_else(|| panic!("no field list in: {message}"))
        .1;
    tail.split('`')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .collect()
}

/// The keys the scene parser accepts, by table ("" for the top level), from its own error for an
/// unknown key.
fn scene_keys() -> Vec<(&'static str, Vec<String>)> {
    let probe = |text: &str| match Scene::from_toml_str(text) {
        Ok(_) => panic!("an unknown key was accepted:\n{text}"),
        Err(e) => expected_fields(&e.to_string()),
    };
    vec![
        ("", probe("no_such_key = 1\n")),
        ("camera", probe("[camera]\nno_such_key = 1\n")),
        ("object", probe("[object]\nno_such_key = 1\n")),
        ("material", probe("[material]\nno_such_key = 1\n")),
        (
            "light",
            probe("[[light]]\nkind = \"point\"\nno_such_key = 1\n"),
        ),
        ("render", probe("[render]\nno_such_key = 1\n")),
        (
            "texture",
            probe("[[texture]]\nuniform = \"m\"\nfile = \"f.png\"\nno_such_key = 1\n"),
        ),
    ]
}

#[test]
fn every_scene_field_the_parser_accepts_is_in_the_manual_and_back() {
    let page = doc("scenes.md");
    let keys = scene_keys();
    let tables: Vec<&str> = keys.iter().skip(1).map(|(t, _)| *t).collect();
    let mut accepted = BTreeSet::new();
    for (table, fields) in &keys {
        assert!(fields.len() > 1, "{table}: {fields:?}");
        for f in fields {
            if table.is_empty() {
                if tables.contains(&f.as_str()) {
                    continue; // a table, checked below
                }
                accepted.insert(f.clone());
            } else {
                accepted.insert(format!("{table}.{f}"));
            }
        }
    }
    // The top level names exactly the tables probed (a new table would need a probe here).
    let top: BTreeSet<&str> = keys[0].1.iter().map(String::as_str).collect();
    for t in &tables {
        assert!(top.contains(t), "{t} is not a top-level table: {top:?}");
    }
    for key in &accepted {
        assert!(
            page.contains(&format!("| `{key}` |")),
            "docs/scenes.md has no row for `{key}`"
        );
    }
    // Every row of the field tables is a key the parser accepts.
    for line in page.lines() {
        if let Some(rest) = line.strip_prefix("| `") {
            let key = &rest[..rest.find('`').unwrap()];
            assert!(
                accepted.contains(key),
                "docs/scenes.md documents `{key}`, which the parser does not accept"
            );
        }
    }
    for t in [
        "[camera]",
        "[object]",
        "[material]",
        "[[light]]",
        "[render]",
    ] {
        assert!(page.contains(t), "{t}");
    }
}

/// What the manual says about lights and the render table, checked on the parser.
#[test]
fn the_scene_manuals_claims_hold() {
    // Any [[light]] replaces both default lights.
    let one = Scene::from_toml_str("[[light]]\nkind = \"spot\"\n").unwrap();
    assert_eq!(one.lights.len(), 1);
    assert_eq!(Scene::default().lights.len(), 2);
    assert!(Scene::from_toml_str("light = []\n")
        .unwrap()
        .lights
        .is_empty());
    // `kind` is required.
    let e = Scene::from_toml_str("[[light]]\nposition = [1, 1, 1]\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("kind"), "{e}");
    // depth_test defaults to true and can be turned off.
    assert!(Scene::default().render.depth_test);
    assert!(
        !Scene::from_toml_str("[render]\ndepth_test = false\n")
            .unwrap()
            .render
            .depth_test
    );
    // rotate is in degrees: 90 about Y takes +X to -Z.
    let s = Scene::from_toml_str("[object]\nrotate = [0, 90, 0]\nscale = [1, 1, 1]\n").unwrap();
    let x = s.world_matrix().transform_vector3(glam::Vec3::X);
    assert!((x - glam::Vec3::NEG_Z).length() < 1e-5, "{x}");
    // The worked example in the manual parses.
    let page = doc("scenes.md");
    let example = page
        .split("```toml\n")
        .nth(1)
        .and_then(|s| s.split("```").next())
        .expect("a toml example");
    Scene::from_toml_str(example).unwrap_or_else(|e| panic!("{e}\n{example}"));
}

#[test]
fn every_profile_name_the_code_accepts_is_in_the_manual() {
    let page = doc("profiles.md");
    let mut documented = BTreeSet::new();
    for line in page.lines() {
        if let Some(rest) = line.strip_prefix("| `") {
            documented.insert(rest[..rest.find('`').unwrap()].to_string());
        }
    }
    for (_, name) in Quantity::NAME {
        assert!(
            documented.contains(*name),
            "quantity `{name}` is not in docs/profiles.md's table"
        );
    }
    for (_, name) in Attribute::NAME {
        assert!(
            documented.contains(*name),
            "attribute `{name}` is not in docs/profiles.md's table"
        );
    }
    // And every row names something a profile accepts.
    for name in &documented {
        assert!(
            Quantity::from_name(name).is_some() || Attribute::from_name(name).is_some(),
            "docs/profiles.md documents `{name}`, which a profile does not accept"
        );
    }
    // The example profile in the manual loads.
    let example = page
        .split("```toml\n")
        .nth(1)
        .and_then(|s| s.split("```").next())
        .expect("a toml example");
    shadecheck::render::Profile::from_toml_str(example)
        .unwrap_or_else(|e| panic!("{e}\n{example}"));
}

/// `shadecheck [SUB...] --help`: its subcommands and its flags.
fn help(path: &[&str]) -> (Vec<String>, Vec<String>) {
    let mut args: Vec<&str> = path.to_vec();
    args.push("--help");
    let o = common::run(&args);
    assert!(o.status.success(), "{args:?}");
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    let mut subs = Vec::new();
    let mut flags = Vec::new();
    let mut section = "";
    for line in text.lines() {
        if !line.starts_with(' ') && line.ends_with(':') {
            section = line.trim_end_matches(':');
            continue;
        }
        let t = line.trim_start();
        match section {
            "Commands" => {
                if let Some(name) = t.split_whitespace().next() {
                    if name != "help" && line.starts_with("  ") && !line.starts_with("   ") {
                        subs.push(name.to_string());
                    }
                }
            }
            "Options" => {
                let t = t.split_once(", ").map_or(t, |(_, rest)| rest);
                if let Some(flag) = t.strip_prefix("--") {
                    let flag = flag.split([' ', '=']).next().unwrap();
                    if flag != "help" && flag != "version" {
                        flags.push(format!("--{flag}"));
                    }
                }
            }
            _ => {}
        }
    }
    (subs, flags)
}

#[test]
fn every_flag_of_every_subcommand_is_in_the_cli_manual() {
    let page = doc("cli.md");
    // Sections: `## shadecheck SUB` up to the next `## `.
    let section = |name: &str| -> String {
        let head = format!("## `shadecheck {name}`");
        let start = page
            .find(&head)
            .unwrap_or_else(|| panic!("docs/cli.md has no section {head}"));
        let body = &page[start + head.len()..];
        body[..body.find("\n## ").unwrap_or(body.len())].to_string()
    };
    let (top, _) = help(&[]);
    assert!(top.len() >= 16, "{top:?}");
    let mut checked = 0;
    let mut stack: Vec<Vec<String>> = top.into_iter().map(|s| vec![s]).collect();
    while let Some(path) = stack.pop() {
        let refs: Vec<&str> = path.iter().map(String::as_str).collect();
        let (subs, flags) = help(&refs);
        if !subs.is_empty() {
            stack.extend(subs.into_iter().map(|s| {
                let mut p = path.clone();
                p.push(s);
                p
            }));
            continue;
        }
        let body = section(&path.join(" "));
        for f in flags {
            assert!(
                body.contains(&format!("`{f}")),
                "docs/cli.md, `shadecheck {}`: {f} is not documented",
                path.join(" ")
            );
            checked += 1;
        }
    }
    assert!(
        checked > 60,
        "only {checked} flags found: is --help parsed?"
    );
}
