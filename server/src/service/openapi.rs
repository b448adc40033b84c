//! The OpenAPI document, generated from the handlers' annotations and the
//! wire types, so it cannot drift from the code.

use utoipa::openapi::schema::{
    AdditionalProperties, Object, ObjectBuilder, OneOfBuilder, Ref, Schema, Type,
};
use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityScheme};
use utoipa::openapi::RefOr;
use utoipa::{Modify, OpenApi};

use crate::learn::profile::LearnerProfile;
use crate::learn::tunables::{TunableKind, LEARNER_TUNABLES};
use crate::service::params::{ACTION_MODE_NAMES, SESSION_ONLY_KEYS};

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
    modifiers(&BearerToken, &SessionParamsSchema, &SessionRouteAnswers)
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

/// Describes a session's `params` from the table of tunables
/// ([`LEARNER_TUNABLES`]): every key with its type, range or names, so the
/// schema is as strict as the server's validation.
struct SessionParamsSchema;

fn tunable_schema(kind: TunableKind, meaning: &str) -> Schema {
    let described = ObjectBuilder::new().description(Some(meaning));
    let schema = match kind {
        TunableKind::Number {
            min,
            max,
            min_exclusive,
        } => {
            let typed = described.schema_type(Type::Number).maximum(Some(max));
            if min_exclusive {
                typed.exclusive_minimum(Some(min))
            } else {
                typed.minimum(Some(min))
            }
        }
        TunableKind::Count { min, max } => described
            .schema_type(Type::Integer)
            .minimum(Some(min as f64))
            .maximum(Some(max as f64)),
        TunableKind::Flag => described.schema_type(Type::Boolean),
        TunableKind::Choice(names) => described
            .schema_type(Type::String)
            .enum_values(Some(names.iter().copied())),
    };
    Schema::Object(schema.build())
}

fn session_params_schema() -> Schema {
    let meaning_of = |key: &str| {
        SESSION_ONLY_KEYS
            .iter()
            .find(|(known, _)| *known == key)
            .map_or("", |(_, meaning)| meaning)
    };
    let mut object = ObjectBuilder::new()
        .schema_type(Type::Object)
        .description(Some(
            "The learner's tunables (docs/tunables.md), applied on top of `profile`; \
             as answered, every value resolved",
        ))
        .additional_properties(Some(AdditionalProperties::<Schema>::FreeForm(false)))
        .property(
            "profile",
            tunable_schema(
                TunableKind::Choice(&LearnerProfile::NAMES),
                meaning_of("profile"),
            ),
        )
        .property(
            "actions",
            tunable_schema(
                TunableKind::Choice(&ACTION_MODE_NAMES),
                meaning_of("actions"),
            ),
        )
        .property(
            "seed",
            ObjectBuilder::new()
                .schema_type(Type::Integer)
                .minimum(Some(0.0))
                .description(Some(meaning_of("seed")))
                .build(),
        );
    for row in &LEARNER_TUNABLES {
        object = object.property(row.key, tunable_schema(row.kind, row.meaning));
    }
    Schema::Object(object.build())
}

fn set_property(schema: Option<&mut RefOr<Schema>>, name: &str, value: RefOr<Schema>) {
    if let Some(RefOr::T(Schema::Object(Object { properties, .. }))) = schema {
        properties.insert(name.to_string(), value);
    }
}

impl Modify for SessionParamsSchema {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        let components = openapi.components.get_or_insert_with(Default::default);
        components
            .schemas
            .insert("SessionParams".into(), session_params_schema().into());
        let reference = || RefOr::Ref(Ref::from_schema_name("SessionParams"));
        // A request may leave `params` out or send null: the defaults.
        let optional = OneOfBuilder::new()
            .item(reference())
            .item(ObjectBuilder::new().schema_type(Type::Null))
            .into();
        set_property(
            components.schemas.get_mut("CreateSessionRequest"),
            "params",
            optional,
        );
        set_property(
            components.schemas.get_mut("SessionCreated"),
            "params",
            reference(),
        );
    }
}

/// Documents what every route of one session answers besides its own
/// statuses: 401 for a token that opens no session and 404 for a session
/// that does not exist or is not the token's (`registry::authorize`), so no
/// route of a session can leave them out.
struct SessionRouteAnswers;

impl Modify for SessionRouteAnswers {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        use utoipa::openapi::content::Content;
        use utoipa::openapi::path::Operation;
        use utoipa::openapi::response::ResponseBuilder;
        let error = |description: &str| {
            ResponseBuilder::new()
                .description(description)
                .content(
                    "application/json",
                    Content::new(Some(Ref::from_schema_name("ErrorBody"))),
                )
                .build()
        };
        for (path, item) in openapi.paths.paths.iter_mut() {
            if !path.starts_with("/api/sessions/{id}") {
                continue;
            }
            let operations: [&mut Option<Operation>; 4] = [
                &mut item.get,
                &mut item.post,
                &mut item.put,
                &mut item.delete,
            ];
            for operation in operations.into_iter().flatten() {
                let answers = &mut operation.responses.responses;
                answers
                    .entry("401".into())
                    .or_insert_with(|| error("no token, or one that opens no session").into());
                answers
                    .entry("404".into())
                    .or_insert_with(|| error("no such session for this token").into());
            }
        }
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
    fn every_route_of_a_session_documents_401_and_404() {
        let document = serde_json::to_value(openapi_json()).expect("the document as JSON");
        let paths = document["paths"].as_object().expect("paths");
        let mut operations = 0;
        for (path, item) in paths
            .iter()
            .filter(|(path, _)| path.starts_with("/api/sessions/{id}"))
        {
            for (method, operation) in item.as_object().expect("a path item") {
                for status in ["401", "404"] {
                    assert!(
                        operation["responses"].get(status).is_some(),
                        "{method} {path} does not document {status}"
                    );
                }
                operations += 1;
            }
        }
        assert!(operations >= 9, "{operations} session operations");
    }

    #[test]
    fn the_params_schema_is_the_table_of_tunables() {
        let document = serde_json::to_value(openapi_json()).expect("the document as JSON");
        let schema = &document["components"]["schemas"]["SessionParams"];
        assert_eq!(schema["additionalProperties"], false, "{schema}");
        let alpha = &schema["properties"]["alpha"];
        assert_eq!(alpha["type"], "number", "{alpha}");
        assert_eq!(alpha["exclusiveMinimum"], 0.0, "{alpha}");
        assert_eq!(alpha["maximum"], 1.0, "{alpha}");
        assert_eq!(schema["properties"]["max_hold_steps"]["type"], "integer");
        assert_eq!(
            schema["properties"]["credit"]["enum"],
            serde_json::json!(["delay", "arrival"])
        );
        assert_eq!(
            schema["properties"].as_object().map(|keys| keys.len()),
            Some(LEARNER_TUNABLES.len() + SESSION_ONLY_KEYS.len())
        );
        let request = &document["components"]["schemas"]["CreateSessionRequest"];
        assert_eq!(
            request["properties"]["params"]["oneOf"][0]["$ref"],
            "#/components/schemas/SessionParams",
            "{request}"
        );
        let created = &document["components"]["schemas"]["SessionCreated"];
        assert_eq!(
            created["properties"]["params"]["$ref"],
            "#/components/schemas/SessionParams"
        );
    }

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
