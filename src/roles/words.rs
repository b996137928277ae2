//! Identifier words: `uModelViewMatrix` → `model view matrix`, `u_MVMatrix` → `mv matrix`,
//! `k_d` → `kd`. Case folded; the prefixes real programs put on uniforms (`u_`, `u`, `m`, `in`)
//! and the type words (`matrix`, `mat`) dropped, so that the vocabulary matches meanings.

/// The raw words of an identifier: split at `_`, digits and lower→upper case changes; an
/// upper-case run keeps its last letter for the next word (`MVMatrix` → `MV`, `Matrix`).
pub fn split(name: &str) -> Vec<String> {
    let chars: Vec<char> = name.chars().collect();
    let mut out = Vec::new();
    let mut cur = String::new();
    for (i, &c) in chars.iter().enumerate() {
        if !c.is_ascii_alphabetic() {
            if !cur.is_empty() {
                out.push(std::mem::take(&mut cur));
            }
            continue;
        }
        if let Some(&prev) = cur.chars().last().as_ref() {
            let next = chars.get(i + 1).copied();
            let boundary = (prev.is_ascii_lowercase() && c.is_ascii_uppercase())
                || (prev.is_ascii_uppercase()
                    && c.is_ascii_uppercase()
                    && next.is_some_and(|n| n.is_ascii_lowercase()));
            if boundary {
                out.push(std::mem::take(&mut cur));
            }
        }
        cur.push(c);
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out.into_iter().map(|w| w.to_ascii_lowercase()).collect()
}

/// The words that carry meaning: prefixes and type words dropped, runs of single letters
/// joined (`k_d` → `kd`, `L_a` → `la`).
pub(crate) fn meaningful(name: &str) -> Vec<String> {
    let mut w = split(name);
    // `u_`/`u`/`a_`/`in`/`m` prefixes, only when something follows them.
    while w.len() > 1 && matches!(w[0].as_str(), "u" | "a" | "in" | "m" | "g" | "uni" | "var") {
        w.remove(0);
    }
    w.retain(|x| {
        !matches!(
            x.as_str(),
            "matrix" | "mat" | "mtx" | "uniform" | "uniforms"
        )
    });
    let mut out: Vec<String> = Vec::new();
    let mut run = String::new();
    for x in w {
        if x.len() == 1 {
            run.push_str(&x);
        } else {
            if !run.is_empty() {
                out.push(std::mem::take(&mut run));
            }
            out.push(x);
        }
    }
    if !run.is_empty() {
        out.push(run);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn words_of_real_names() {
        assert_eq!(meaningful("uModelViewMatrix"), ["model", "view"]);
        assert_eq!(meaningful("u_MVMatrix"), ["mv"]);
        assert_eq!(meaningful("k_d"), ["kd"]);
        assert_eq!(meaningful("L_a"), ["la"]);
        assert_eq!(meaningful("mModel"), ["model"]);
        assert_eq!(meaningful("M"), ["m"]);
        assert_eq!(meaningful("u_n_lights"), ["n", "lights"]);
        assert_eq!(
            meaningful("spotLightCutoffStartDeg"),
            ["spot", "light", "cutoff", "start", "deg"]
        );
        assert_eq!(meaningful("MVP"), ["mvp"]);
        assert_eq!(meaningful("view_project_mat"), ["view", "project"]);
        assert_eq!(
            meaningful("light_in_eye_space"),
            ["light", "in", "eye", "space"]
        );
    }
}
