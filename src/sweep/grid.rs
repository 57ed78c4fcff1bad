//! `[sweep.grid]`: parameter grids (`grid.csv` in docs/FORMATS.md).
//!
//! The grid maps dotted scenario keys to value lists; a sweep runs at every point of
//! their cartesian product (keys in sorted order, the last varying fastest). A point
//! is applied to the scenario's own TOML value tree — the key set, `[sweep.grid]`
//! removed — which is then deserialised and validated again, so any scenario key
//! works and a bad value is refused with the schema's or the validator's message,
//! naming the grid key and the point.

use crate::scenario::validate::{CELL_BYTES, MAX_MEMORY, bytes};
use crate::scenario::{ConfigError, LoadedScenario, validate};
use crate::world::World;

/// One point of a grid: its values and the scenario and world they give.
#[derive(Debug)]
pub struct GridPoint {
    /// (dotted key, value), in grid key order.
    pub values: Vec<(String, toml::Value)>,
    pub scenario: LoadedScenario,
    pub world: World,
}

impl GridPoint {
    /// The values as text, as `runs.csv` and `grid.csv` show them.
    pub fn labels(&self) -> Vec<String> {
        self.values.iter().map(|(_, v)| v.to_string()).collect()
    }
}

/// The grid keys of `ls`, in point order.
pub fn keys(ls: &LoadedScenario) -> Vec<String> {
    ls.scenario.sweep.grid.keys().cloned().collect()
}

/// Most points of one grid.
pub const MAX_POINTS: usize = 100_000;

/// Every point of the grid of `ls` (one point with no values without a grid),
/// each validated; all problems are reported.
pub fn points(ls: &LoadedScenario, world: &World) -> Result<Vec<GridPoint>, Vec<ConfigError>> {
    let grid = &ls.scenario.sweep.grid;
    if grid.is_empty() {
        return Ok(vec![GridPoint {
            values: Vec::new(),
            scenario: ls.clone(),
            world: world.clone(),
        }]);
    }
    let bad = |key: &str, m: String| ls.error(&format!("sweep.grid.{key}"), m);
    let mut errors = Vec::new();
    for (k, v) in grid {
        if v.is_empty() {
            errors.push(bad(k, "needs at least one value".into()));
        }
        if k.starts_with("sweep.grid") || k.split('.').any(str::is_empty) {
            errors.push(bad(k, "is not a scenario key a grid can set".into()));
        }
    }
    // Checked: 64 keys of 2 values would wrap a plain product to 0 points.
    let n = grid
        .values()
        .try_fold(1usize, |a, v| a.checked_mul(v.len()));
    if n.is_none_or(|n| n > MAX_POINTS) {
        let count = n.map_or_else(|| "more than 2⁶⁴".to_string(), |n| n.to_string());
        errors.push(bad(
            grid.keys().next().map_or("", String::as_str),
            format!("the grid has {count} points, more than the {MAX_POINTS} allowed"),
        ));
    }
    let n = n.unwrap_or(0);
    // Every point keeps its own world: a big map times many points must fit.
    let cells = (world.grid.width * world.grid.height) as f64;
    let held = n as f64 * cells * CELL_BYTES;
    if errors.is_empty() && held > MAX_MEMORY {
        errors.push(bad(
            grid.keys().next().map_or("", String::as_str),
            format!(
                "the grid's {n} points would hold {n} copies of the {} map (about {}), over the limit of {}: use fewer points, or sweeps over parts of the grid",
                bytes(cells * CELL_BYTES),
                bytes(held),
                bytes(MAX_MEMORY)
            ),
        ));
    }
    if !errors.is_empty() {
        return Err(errors);
    }
    let base: toml::Table = ls
        .text
        .parse()
        .map_err(|e: toml::de::Error| vec![ConfigError::new(&ls.file, None, e.to_string())])?;
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        // Mixed radix, last key fastest.
        let mut rest = i;
        let mut values = Vec::with_capacity(grid.len());
        for (k, list) in grid.iter().rev() {
            values.push((k.clone(), list[rest % list.len()].clone()));
            rest /= list.len();
        }
        values.reverse();
        match apply(ls, &base, &values, GRID) {
            Ok((scenario, world)) => out.push(GridPoint {
                values,
                scenario,
                world,
            }),
            Err(e) => errors.extend(e),
        }
    }
    if errors.is_empty() {
        Ok(out)
    } else {
        Err(errors)
    }
}

/// `ls` with the dotted keys of `values` set as a grid point sets them, deserialised and
/// validated afresh; its own `[sweep.grid]` stays. The Python bindings' `overrides`: errors
/// name the key as `overrides.<key>`.
pub fn with_values(
    ls: &LoadedScenario,
    values: &[(String, toml::Value)],
) -> Result<(LoadedScenario, World), Vec<ConfigError>> {
    let base: toml::Table = ls
        .text
        .parse()
        .map_err(|e: toml::de::Error| vec![ConfigError::new(&ls.file, None, e.to_string())])?;
    apply(ls, &base, values, OVERRIDES)
}

/// Where a point's values come from, as its errors name them.
struct Via {
    /// Prefix of the key an error names.
    prefix: &'static str,
    /// What the values are, in "at {what} k = v".
    what: &'static str,
    /// Keep the scenario's own `[sweep.grid]` (overrides of a sweep's base).
    keep_grid: bool,
}

const GRID: Via = Via {
    prefix: "sweep.grid",
    what: "grid point",
    keep_grid: false,
};
const OVERRIDES: Via = Via {
    prefix: "overrides",
    what: "overrides",
    keep_grid: true,
};

fn describe(values: &[(String, toml::Value)]) -> String {
    values
        .iter()
        .map(|(k, v)| format!("{k} = {v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The scenario of one grid point, deserialised and validated afresh.
fn apply(
    ls: &LoadedScenario,
    base: &toml::Table,
    values: &[(String, toml::Value)],
    via: Via,
) -> Result<(LoadedScenario, World), Vec<ConfigError>> {
    let at = describe(values);
    let mut doc = base.clone();
    if let Some(toml::Value::Table(sw)) = doc.get_mut("sweep")
        && !via.keep_grid
    {
        sw.remove("grid");
    }
    let prefix = via.prefix;
    for (key, v) in values {
        set(&mut doc, key, v.clone()).map_err(|m| vec![ls.error(&format!("{prefix}.{key}"), m)])?;
    }
    let wrap = |key: &str, e: &ConfigError| {
        ls.error(
            &format!("{prefix}.{key}"),
            format!("at {} {at}: {}", via.what, e.message),
        )
    };
    let first_key = values.first().map_or("", |(k, _)| k.as_str());
    let text = toml::to_string(&doc)
        .map_err(|e| vec![ls.error(&format!("{prefix}.{first_key}"), e.to_string())])?;
    let point =
        LoadedScenario::from_text(ls.file.clone(), ls.source.clone(), text).map_err(|e| {
            // Name the grid key the error is about when the parser says which.
            let key = values
                .iter()
                .map(|(k, _)| k.as_str())
                .find(|k| {
                    e.key
                        .as_deref()
                        .is_some_and(|ek| ek == *k || k.starts_with(ek))
                })
                .unwrap_or(first_key);
            vec![wrap(key, &e)]
        })?;
    let (world, _) = validate::validate(&point).map_err(|errors| {
        errors
            .iter()
            .map(|e| {
                let key = values
                    .iter()
                    .map(|(k, _)| k.as_str())
                    .find(|k| e.key.as_deref() == Some(*k))
                    .unwrap_or(first_key);
                wrap(key, e)
            })
            .collect::<Vec<_>>()
    })?;
    Ok((point, world))
}

/// Set dotted `key` of `doc` to `v`, creating tables on the way.
fn set(doc: &mut toml::Table, key: &str, v: toml::Value) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    let (last, path) = parts.split_last().ok_or("empty key")?;
    let mut t = doc;
    for (i, p) in path.iter().enumerate() {
        let entry = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let kind = entry.type_str();
        t = entry.as_table_mut().ok_or_else(|| {
            format!(
                "`{}` is a {kind}, not a table, so `{key}` cannot be set",
                parts[..=i].join(".")
            )
        })?;
    }
    t.insert(last.to_string(), v);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with_grid(grid: &str) -> Result<Vec<GridPoint>, Vec<ConfigError>> {
        let base = LoadedScenario::embedded_default();
        let text = format!("{}\n[sweep.grid]\n{grid}\n", base.text);
        let ls = LoadedScenario::from_text(base.file, base.source, text).map_err(|e| vec![e])?;
        let (world, _) = validate::validate(&ls)?;
        points(&ls, &world)
    }

    #[test]
    fn cartesian_product_last_key_fastest() {
        let p = with_grid(
            "\"filter.particles\" = [10, 30]\n\"camera.meters_per_pixel\" = [0.01, 0.02, 0.03]",
        )
        .unwrap();
        assert_eq!(p.len(), 6);
        // Sorted keys: camera.meters_per_pixel, then filter.particles (fastest).
        assert_eq!(p[0].labels(), ["0.01", "10"]);
        assert_eq!(p[1].labels(), ["0.01", "30"]);
        assert_eq!(p[5].labels(), ["0.03", "30"]);
        assert_eq!(p[1].scenario.scenario.filter.particles, 30);
        assert_eq!(p[5].scenario.scenario.camera.meters_per_pixel, 0.03);
        assert!(p[0].scenario.scenario.sweep.grid.is_empty());
    }

    #[test]
    fn bad_points_name_the_key() {
        let e = with_grid("\"filter.particles\" = [10, \"many\"]").unwrap_err();
        let text = e
            .iter()
            .map(|e| e.to_string())
            .collect::<Vec<_>>()
            .join("\n");
        assert!(
            text.contains("filter.particles") && text.contains("\"many\""),
            "{text}"
        );
        let e = with_grid("\"filter.particels\" = [10]").unwrap_err();
        let text = e
            .iter()
            .map(|e| e.to_string())
            .collect::<Vec<_>>()
            .join("\n");
        assert!(text.contains("particels"), "{text}");
        let e = with_grid("\"name.x\" = [1]").unwrap_err();
        assert!(e[0].to_string().contains("not a table"), "{}", e[0]);
        assert!(with_grid("\"filter.particles\" = []").is_err());
    }
}
