//! Names of keys: the closest known one to a typo, and the unit a key's name ends with.
//!
//! Every quantity in the project's configs carries its SI unit in its name (`k_n_per_m`,
//! `watchdog_s`), so a key that names a known quantity in another unit (`l0_mm`, `watchdog_ms`)
//! or in none (`l0`) gets "wrong unit" instead of "unknown key".

/// The candidate nearest to `name` by edit distance, if near enough to be a plausible typo.
pub fn closest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let limit = (name.chars().count() / 3).max(2);
    candidates
        .into_iter()
        .map(|c| (strsim::levenshtein(name, c), c))
        .filter(|(d, _)| *d <= limit)
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

/// Words a unit suffix is made of, SI or not, so that `l0_mm` or `k_lbf_per_in` is recognised as
/// "the right quantity in the wrong unit" rather than a mere typo.
const UNIT_WORDS: &[&str] = &[
    "m", "mm", "cm", "um", "km", "in", "inch", "inches", "ft", "feet", "foot", "yd", "mi", "meter",
    "meters", "metre", "metres", "kg", "g", "mg", "gram", "grams", "lb", "lbs", "lbf", "lbm", "oz",
    "kgf", "n", "kn", "newton", "newtons", "s", "ms", "us", "sec", "secs", "second", "seconds",
    "min", "h", "hr", "a", "ma", "ka", "amp", "amps", "ampere", "amperes", "per", "rad", "deg",
    "degree", "degrees", "rev", "hz", "khz", "rpm", "s2", "sec2", "m2", "in2", "ft2", "mps", "ips",
    "fps", "pct", "percent", "ratio", "nm",
];

/// The words of the project's own (SI) unit suffixes, with how a person writes each.
const SI_WORDS: &[(&str, &str)] = &[
    ("m", "m"),
    ("kg", "kg"),
    ("s", "s"),
    ("n", "N"),
    ("a", "A"),
    ("rad", "rad"),
    ("rev", "rev"),
    ("nm", "N·m"),
    ("s2", "s²"),
    ("m2", "m²"),
    ("hz", "Hz"),
];

/// `_`-separated words that all name units: a unit suffix, SI or not.
pub fn looks_like_unit(suffix: &str) -> bool {
    !suffix.is_empty() && suffix.split('_').all(|w| UNIT_WORDS.contains(&w))
}

fn is_si_word(w: &str) -> bool {
    w == "per" || SI_WORDS.iter().any(|(s, _)| *s == w)
}

/// The SI unit suffix a key's name ends with (`watchdog_s` → `s`, `lead_m_per_rev` →
/// `m_per_rev`), empty for a dimensionless name. The longest run of SI unit words at the end,
/// not starting with `per` and leaving a non-empty stem.
pub fn si_suffix(name: &str) -> &str {
    let words: Vec<&str> = name.split('_').collect();
    let mut start = words.len();
    while start > 1 && is_si_word(words[start - 1]) {
        start -= 1;
    }
    while start < words.len() && words[start] == "per" {
        start += 1;
    }
    if start == words.len() {
        return "";
    }
    let stem_len: usize = words[..start].iter().map(|w| w.len() + 1).sum();
    &name[stem_len..]
}

/// How a person writes the unit of an SI suffix: `n_s_per_m` → `N·s/m`, `m_per_s2` → `m/s²`.
pub fn unit_text(suffix: &str) -> String {
    let side = |words: &str| -> String {
        let parts: Vec<&str> = words
            .split('_')
            .map(|w| {
                SI_WORDS
                    .iter()
                    .find(|(s, _)| *s == w)
                    .map_or(w, |(_, t)| *t)
            })
            .collect();
        parts.join("·")
    };
    match suffix.split_once("_per_") {
        Some((num, den)) => format!("{}/{}", side(num), side(den)),
        None => side(suffix),
    }
}

/// The stem of `name` when its suffix is `suffix` (`la_max_m` → `la_max`).
pub fn stem<'a>(name: &'a str, suffix: &str) -> &'a str {
    if suffix.is_empty() {
        return name;
    }
    name.strip_suffix(suffix)
        .and_then(|s| s.strip_suffix('_'))
        .unwrap_or(name)
}

/// Whether `name` is the quantity with stem `stem` in some unit (`l0_mm`, `l0` for `l0`), and
/// the unit it was written in (empty: none).
pub fn unit_of_same_quantity<'a>(name: &'a str, stem: &str) -> Option<&'a str> {
    if name == stem {
        return Some("");
    }
    name.strip_prefix(stem)
        .and_then(|r| r.strip_prefix('_'))
        .filter(|r| looks_like_unit(r))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suffixes_are_the_trailing_si_words() {
        assert_eq!(si_suffix("k_n_per_m"), "n_per_m");
        assert_eq!(si_suffix("watchdog_s"), "s");
        assert_eq!(si_suffix("lead_m_per_rev"), "m_per_rev");
        assert_eq!(si_suffix("torque_constant_nm_per_a"), "nm_per_a");
        assert_eq!(si_suffix("ms_kg"), "kg");
        assert_eq!(si_suffix("inertia_hip_kg_m2"), "kg_m2");
        assert_eq!(si_suffix("zeta"), "");
        assert_eq!(si_suffix("node_id"), "");
        assert_eq!(si_suffix("m"), "");
        assert_eq!(si_suffix("drive_rate_hz"), "hz");
    }

    #[test]
    fn unit_texts_read_as_written() {
        assert_eq!(unit_text("n_s_per_m"), "N·s/m");
        assert_eq!(unit_text("m_per_s2"), "m/s²");
        assert_eq!(unit_text("kg_m2"), "kg·m²");
        assert_eq!(unit_text("rad_s_per_m"), "rad·s/m");
        assert_eq!(unit_text("nm_per_a"), "N·m/A");
        assert_eq!(unit_text("n_m"), "N·m");
        assert_eq!(unit_text("hz"), "Hz");
    }

    #[test]
    fn typos_and_units_are_told_apart() {
        assert_eq!(
            closest("gama_n_per_a", ["gamma_n_per_a", "k_n_per_m"]),
            Some("gamma_n_per_a")
        );
        assert_eq!(closest("wobble_factor", ["zeta", "mu_m_per_s"]), None);
        assert_eq!(unit_of_same_quantity("l0_mm", "l0"), Some("mm"));
        assert_eq!(unit_of_same_quantity("l0", "l0"), Some(""));
        assert_eq!(unit_of_same_quantity("l0_x", "l0"), None);
    }
}
