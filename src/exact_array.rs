//! Fixed-length arrays in model files, read strictly. serde reads `[T; N]` from the first N values
//! of an array and (with the `toml` crate) ignores any after them, so a 4-value `rcm_position_m`
//! would load as its first three; these read the whole array and refuse any other length, naming
//! it (serde_path_to_error adds the field). Use with `#[serde(deserialize_with = "exact")]`, or
//! `#[serde(default, deserialize_with = "exact_opt")]` for an optional one.

use serde::de::{Deserialize, Deserializer, Error};

/// Exactly `N` values.
pub fn exact<'de, D, T, const N: usize>(deserializer: D) -> Result<[T; N], D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    let values = Vec::<T>::deserialize(deserializer)?;
    let found = values.len();
    values
        .try_into()
        .map_err(|_| D::Error::invalid_length(found, &format!("an array of {N} values").as_str()))
}

/// Absent, or exactly `N` values.
pub fn exact_opt<'de, D, T, const N: usize>(deserializer: D) -> Result<Option<[T; N]>, D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    exact(deserializer).map(Some)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    struct Arm {
        #[serde(deserialize_with = "exact")]
        rcm_position_m: [f64; 3],
        #[serde(default, deserialize_with = "exact_opt")]
        home_tip_m: Option<[f64; 3]>,
    }

    fn load(text: &str) -> Result<Arm, serde_path_to_error::Error<toml::de::Error>> {
        serde_path_to_error::deserialize(toml::Deserializer::new(text))
    }

    #[test]
    fn only_the_exact_length_loads_and_the_error_names_field_and_length() {
        let arm = load("rcm_position_m = [1.0, 2.0, 3.0]").unwrap();
        assert_eq!(
            (arm.rcm_position_m, arm.home_tip_m),
            ([1.0, 2.0, 3.0], None)
        );
        let arm = load("rcm_position_m = [1.0, 2.0, 3.0]\nhome_tip_m = [0.0, 0.0, 0.1]").unwrap();
        assert_eq!(arm.home_tip_m, Some([0.0, 0.0, 0.1]));
        for (text, length) in [
            ("rcm_position_m = [1.0, 2.0, 3.0, 4.0]", "4"),
            ("rcm_position_m = [1.0, 2.0]", "2"),
            (
                "rcm_position_m = [0.0, 0.0, 0.0]\nhome_tip_m = [1.0, 2.0, 3.0, 4.0]",
                "4",
            ),
        ] {
            let e = load(text).unwrap_err().to_string();
            let field = text.lines().last().unwrap().split(' ').next().unwrap();
            assert!(
                e.contains(field) && e.contains(&format!("invalid length {length}")),
                "{e}"
            );
            assert!(e.contains("an array of 3 values"), "{e}");
        }
    }
}
