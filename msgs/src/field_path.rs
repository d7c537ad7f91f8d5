//! Field names for the position where a CDR decode failed.
//!
//! CDR carries no field names: a struct is its fields in order, so the decoder sees a message
//! as nested sequences and knows where it failed only as indices (`[3][2]`: the fourth field,
//! its third element). [`name`] turns those indices into the path a user reads
//! (`context_weights[2]`, `markers[1].points[0].x`): it walks the type's serde description
//! with a probe deserializer that records the field names each struct declares, feeding
//! default values to the fields before the failing one.

use serde::de::{self, DeserializeSeed, Deserializer, SeqAccess, Visitor};

/// The readable path of the field at `indices` within `T`.
pub(crate) fn name<'de, T: de::Deserialize<'de>>(indices: &[usize]) -> String {
    if indices.is_empty() {
        // The message itself (and no probe: a sequence visitor would ask for elements forever).
        return ".".to_string();
    }
    let mut names = Vec::new();
    // The probe always ends in an error (at the end of the path, or where the type has no
    // further structure); what it recorded on the way is the answer.
    let _ = T::deserialize(Probe {
        path: Some(indices),
        names: &mut names,
    });
    let mut out = String::new();
    for (depth, &index) in indices.iter().enumerate() {
        match names.get(depth) {
            Some(Some(field)) => {
                if !out.is_empty() {
                    out.push('.');
                }
                out.push_str(field);
            }
            _ => out.push_str(&format!("[{index}]")),
        }
    }
    out
}

/// What the probe says when it has gone as far as it should.
#[derive(Debug)]
struct Stop;

impl std::fmt::Display for Stop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("probe stopped")
    }
}

impl std::error::Error for Stop {}

impl de::Error for Stop {
    fn custom<M: std::fmt::Display>(_: M) -> Self {
        Stop
    }
}

/// Deserializes default values; on the path (`path: Some`), a struct records the name of the
/// field the path goes into (a sequence records `None`) and descends into it.
struct Probe<'p, 'i> {
    /// The remaining indices, if this value lies on the path.
    path: Option<&'i [usize]>,
    /// Per depth, the field name (`None` for a sequence element).
    names: &'p mut Vec<Option<&'static str>>,
}

struct Elements<'p, 'i> {
    path: Option<&'i [usize]>,
    names: &'p mut Vec<Option<&'static str>>,
    next: usize,
    /// Elements to yield off the path.
    len: usize,
}

impl<'de> SeqAccess<'de> for Elements<'_, '_> {
    type Error = Stop;

    fn next_element_seed<S: DeserializeSeed<'de>>(
        &mut self,
        seed: S,
    ) -> Result<Option<S::Value>, Stop> {
        let i = self.next;
        self.next += 1;
        match self.path {
            Some([target, rest @ ..]) if i == *target => {
                if rest.is_empty() {
                    return Err(Stop);
                }
                seed.deserialize(Probe {
                    path: Some(rest),
                    names: self.names,
                })
                .map(Some)
            }
            Some([target, ..]) if i > *target => Err(Stop),
            Some(_) => seed
                .deserialize(Probe {
                    path: None,
                    names: self.names,
                })
                .map(Some),
            None if i < self.len => seed
                .deserialize(Probe {
                    path: None,
                    names: self.names,
                })
                .map(Some),
            None => Ok(None),
        }
    }
}

impl<'de> Probe<'_, '_> {
    fn elements<V: Visitor<'de>>(
        self,
        field_names: Option<&'static [&'static str]>,
        visitor: V,
    ) -> Result<V::Value, Stop> {
        let len = field_names.map_or(0, <[_]>::len);
        if let Some(path) = self.path {
            let name = field_names.and_then(|f| path.first().and_then(|&i| f.get(i).copied()));
            self.names.push(name);
        }
        visitor.visit_seq(Elements {
            path: self.path,
            names: self.names,
            next: 0,
            len,
        })
    }
}

macro_rules! zero {
    ($($method:ident => $visit:ident($value:expr)),* $(,)?) => {
        $(fn $method<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Stop> {
            if self.path.is_some() {
                return Err(Stop);
            }
            visitor.$visit($value)
        })*
    };
}

impl<'de> Deserializer<'de> for Probe<'_, '_> {
    type Error = Stop;

    zero! {
        deserialize_any => visit_u64(0),
        deserialize_bool => visit_bool(false),
        deserialize_i8 => visit_i8(0),
        deserialize_i16 => visit_i16(0),
        deserialize_i32 => visit_i32(0),
        deserialize_i64 => visit_i64(0),
        deserialize_u8 => visit_u8(0),
        deserialize_u16 => visit_u16(0),
        deserialize_u32 => visit_u32(0),
        deserialize_u64 => visit_u64(0),
        deserialize_f32 => visit_f32(0.0),
        deserialize_f64 => visit_f64(0.0),
        deserialize_char => visit_char('\0'),
        deserialize_str => visit_str(""),
        deserialize_string => visit_str(""),
        deserialize_bytes => visit_bytes(&[]),
        deserialize_byte_buf => visit_bytes(&[]),
        deserialize_identifier => visit_u64(0),
    }

    fn deserialize_option<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Stop> {
        if self.path.is_some() {
            return Err(Stop);
        }
        visitor.visit_none()
    }

    fn deserialize_unit<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Stop> {
        if self.path.is_some() {
            return Err(Stop);
        }
        visitor.visit_unit()
    }

    fn deserialize_ignored_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Stop> {
        self.deserialize_unit(visitor)
    }

    fn deserialize_unit_struct<V: Visitor<'de>>(
        self,
        _: &'static str,
        visitor: V,
    ) -> Result<V::Value, Stop> {
        self.deserialize_unit(visitor)
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        _: &'static str,
        visitor: V,
    ) -> Result<V::Value, Stop> {
        visitor.visit_newtype_struct(self)
    }

    fn deserialize_seq<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Stop> {
        self.elements(None, visitor)
    }

    fn deserialize_tuple<V: Visitor<'de>>(self, _: usize, visitor: V) -> Result<V::Value, Stop> {
        self.elements(None, visitor)
    }

    fn deserialize_tuple_struct<V: Visitor<'de>>(
        self,
        _: &'static str,
        _: usize,
        visitor: V,
    ) -> Result<V::Value, Stop> {
        self.elements(None, visitor)
    }

    fn deserialize_map<V: Visitor<'de>>(self, _: V) -> Result<V::Value, Stop> {
        Err(Stop)
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _: &'static str,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, Stop> {
        self.elements(Some(fields), visitor)
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _: &'static str,
        _: &'static [&'static str],
        _: V,
    ) -> Result<V::Value, Stop> {
        Err(Stop)
    }
}

#[cfg(test)]
mod tests {
    use super::name;
    use crate::foreign::visualization_msgs::MarkerArray;
    use crate::msg::Weights;

    #[test]
    fn indices_become_field_names() {
        assert_eq!(name::<Weights>(&[3, 2]), "context_weights[2]");
        assert_eq!(name::<Weights>(&[0]), "run_id");
        assert_eq!(
            name::<MarkerArray>(&[0, 1, 10, 0, 2]),
            "markers[1].points[0].z"
        );
        assert_eq!(name::<Vec<f64>>(&[5]), "[5]");
        assert_eq!(name::<Vec<f64>>(&[]), ".");
        // An index past the struct's fields: the path as far as it goes.
        assert_eq!(name::<Weights>(&[9]), "[9]");
    }
}
