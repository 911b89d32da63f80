//! `float64[36]` covariance matrices: serde implements arrays only up to 32 elements, so
//! this type writes the 36 doubles as a fixed-length tuple, which CDR encodes without a
//! length prefix, exactly like the C type support.

use std::fmt;

use serde::de::{Error as _, SeqAccess, Visitor};
use serde::ser::SerializeTuple;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// Row-major 6×6 covariance over (x, y, z, rot x, rot y, rot z).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Covariance(pub [f64; 36]);

impl Default for Covariance {
    fn default() -> Self {
        Covariance([0.0; 36])
    }
}

impl Covariance {
    /// A diagonal covariance with the given six variances.
    pub fn diagonal(variances: [f64; 6]) -> Self {
        let mut c = [0.0; 36];
        for (i, v) in variances.iter().enumerate() {
            c[i * 7] = *v;
        }
        Covariance(c)
    }
}

impl Serialize for Covariance {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut tup = serializer.serialize_tuple(36)?;
        for v in &self.0 {
            tup.serialize_element(v)?;
        }
        tup.end()
    }
}

impl<'de> Deserialize<'de> for Covariance {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Covariance;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("36 doubles")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Covariance, A::Error> {
                let mut c = [0.0; 36];
                for (i, slot) in c.iter_mut().enumerate() {
                    *slot = seq
                        .next_element()?
                        .ok_or_else(|| A::Error::invalid_length(i, &self))?;
                }
                Ok(Covariance(c))
            }
        }
        deserializer.deserialize_tuple(36, V)
    }
}
