//! The serde form of a network inside a run's state: its shape and flat parameters.

use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// `#[serde(with = "network")]` for an `EdgeMlp<f32>`: its shape and flat parameters
/// (`f32` values round-trip exactly through JSON with `float_roundtrip`).
pub(crate) mod network {
    use super::*;
    use crate::nn::{EdgeMlp, EdgeMlpConfig};

    #[derive(Serialize)]
    struct NetworkRef<'a> {
        config: EdgeMlpConfig,
        params: &'a [f32],
    }

    #[derive(Deserialize)]
    struct NetworkOwned {
        config: EdgeMlpConfig,
        params: Vec<f32>,
    }

    pub(crate) fn serialize<S: Serializer>(
        net: &EdgeMlp<f32>,
        serializer: S,
    ) -> Result<S::Ok, S::Error> {
        NetworkRef {
            config: net.config(),
            params: net.params(),
        }
        .serialize(serializer)
    }

    pub(crate) fn deserialize<'de, D: Deserializer<'de>>(
        deserializer: D,
    ) -> Result<EdgeMlp<f32>, D::Error> {
        let owned = NetworkOwned::deserialize(deserializer)?;
        if owned.params.iter().any(|p| !p.is_finite()) {
            return Err(serde::de::Error::custom("network parameter is not finite"));
        }
        EdgeMlp::from_params(owned.config, owned.params).map_err(serde::de::Error::custom)
    }

    /// The same for an `Option<EdgeMlp<f32>>`.
    pub(crate) mod option {
        use super::*;

        #[derive(Serialize, Deserialize)]
        struct Wrapper(#[serde(with = "super")] EdgeMlp<f32>);

        #[derive(Serialize)]
        struct WrapperRef<'a>(#[serde(serialize_with = "serialize_ref")] &'a EdgeMlp<f32>);

        fn serialize_ref<S: Serializer>(
            net: &&EdgeMlp<f32>,
            serializer: S,
        ) -> Result<S::Ok, S::Error> {
            super::serialize(net, serializer)
        }

        pub(crate) fn serialize<S: Serializer>(
            value: &Option<EdgeMlp<f32>>,
            serializer: S,
        ) -> Result<S::Ok, S::Error> {
            value.as_ref().map(WrapperRef).serialize(serializer)
        }

        pub(crate) fn deserialize<'de, D: Deserializer<'de>>(
            deserializer: D,
        ) -> Result<Option<EdgeMlp<f32>>, D::Error> {
            Ok(Option::<Wrapper>::deserialize(deserializer)?.map(|w| w.0))
        }
    }
}
