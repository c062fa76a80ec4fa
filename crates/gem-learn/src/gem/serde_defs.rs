//! Serde forms of configuration and proposal types that other modules define without serde, so
//! that a run's configuration and state can be written out in full. The field names are the
//! types' own, so the files read like the Rust structs.

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::graph::{Edge, MappingKind};
use crate::mappings::{MappingConfig, ScaleSampling};
use crate::proposal::{Proposal, ProposalScope};

#[derive(Serialize, Deserialize)]
#[serde(remote = "ScaleSampling", rename_all = "snake_case")]
enum ScaleSamplingDef {
    Choices,
    Uniform { low: f64, high: f64 },
}

#[derive(Serialize, Deserialize)]
#[serde(remote = "MappingConfig")]
pub(crate) struct MappingConfigDef {
    #[serde(with = "ScaleSamplingDef")]
    scale_sampling: ScaleSampling,
    min_length: f64,
    max_length: f64,
    max_shift: f64,
    global_shift: bool,
}

#[derive(Serialize, Deserialize)]
#[serde(remote = "ProposalScope", rename_all = "snake_case")]
pub(crate) enum ProposalScopeDef {
    All,
    GraphOnly,
    MappingsOnly,
}

/// The same JSON as `Proposal`'s own `Serialize`, plus the way back.
#[derive(Serialize, Deserialize)]
#[serde(remote = "Proposal", rename_all = "snake_case")]
enum ProposalDef {
    ToggleMapping { edge: Edge, kind: MappingKind },
    RemoveEdge(Edge),
    AddEdge(Edge),
}

#[derive(Serialize, Deserialize)]
struct ProposalWrapper(#[serde(with = "ProposalDef")] Proposal);

/// `#[serde(with = "option_proposal")]` for an `Option<Proposal>`.
pub(crate) mod option_proposal {
    use super::*;

    pub(crate) fn serialize<S: Serializer>(
        value: &Option<Proposal>,
        serializer: S,
    ) -> Result<S::Ok, S::Error> {
        value.map(ProposalWrapper).serialize(serializer)
    }

    pub(crate) fn deserialize<'de, D: Deserializer<'de>>(
        deserializer: D,
    ) -> Result<Option<Proposal>, D::Error> {
        Ok(Option::<ProposalWrapper>::deserialize(deserializer)?.map(|w| w.0))
    }
}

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
