//! The OpenAPI document, generated from the handlers' annotations and the
//! wire types, so it cannot drift from the code.

use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityScheme};
use utoipa::{Modify, OpenApi};

use crate::service::audio_file::AudioRecognitionWire;
use crate::service::error::{ErrorBody, ErrorDetail};
use crate::service::wire::{
    ComponentWire, CreateSessionRequest, EpisodeSummary, GuessWire, Health, InterpretationKindWire,
    InterpretationWire, PolicyWire, QValuesWire, SessionCreated, SessionStatus,
    StartEpisodeRequest, StateWire, StepWire, UtteranceRequest, VocabularyEntryWire,
    VocabularyWire, WorldWire,
};

/// The API's description.
#[derive(OpenApi)]
#[openapi(
    info(title = "teachbot", description = "Teach a simulated robot a navigation task by voice"),
    paths(
        crate::service::routes::healthz,
        crate::service::routes::create_session,
        crate::service::routes::get_session,
        crate::service::routes::start_episode,
        crate::service::routes::stop_episode,
        crate::service::routes::list_episodes,
        crate::service::routes::episode_steps,
        crate::service::routes::policy,
        crate::service::routes::post_utterance,
        crate::service::routes::list_worlds,
        crate::service::routes::get_vocabulary,
        crate::service::ws::session_socket,
        crate::service::listen::session_listen,
        crate::service::audio_file::post_audio,
    ),
    components(schemas(
        CreateSessionRequest, SessionCreated, SessionStatus, StartEpisodeRequest, EpisodeSummary,
        StepWire, ComponentWire, PolicyWire, StateWire, QValuesWire, UtteranceRequest,
        InterpretationWire, InterpretationKindWire, GuessWire, WorldWire, Health, ErrorBody, ErrorDetail, AudioRecognitionWire,
        VocabularyWire, VocabularyEntryWire
    )),
    modifiers(&BearerToken)
)]
pub struct ApiDoc;

/// Declares the bearer-token scheme the session endpoints use.
struct BearerToken;

impl Modify for BearerToken {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        let components = openapi.components.get_or_insert_with(Default::default);
        components.add_security_scheme(
            "bearer",
            SecurityScheme::Http(HttpBuilder::new().scheme(HttpAuthScheme::Bearer).build()),
        );
    }
}

/// The document as JSON.
pub fn openapi_json() -> utoipa::openapi::OpenApi {
    ApiDoc::openapi()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::interpret::InterpretationKind;

    #[test]
    fn the_document_lists_every_interpretation_kind_the_interpreter_has() {
        let document = serde_json::to_value(openapi_json()).expect("the document as JSON");
        let kinds = &document["components"]["schemas"]["InterpretationKindWire"]["enum"];
        let expected: Vec<&str> = InterpretationKind::ALL
            .into_iter()
            .map(InterpretationKind::name)
            .collect();
        assert_eq!(kinds, &serde_json::json!(expected), "{kinds}");
        let kind_field =
            &document["components"]["schemas"]["InterpretationWire"]["properties"]["kind"];
        assert_eq!(
            kind_field["$ref"], "#/components/schemas/InterpretationKindWire",
            "{kind_field}"
        );
    }
}
