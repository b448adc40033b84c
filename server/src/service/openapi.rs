//! The OpenAPI document, generated from the handlers' annotations and the
//! wire types, so it cannot drift from the code.

use utoipa::openapi::path::{Operation, Parameter, PathItem};
use utoipa::openapi::schema::{
    AdditionalProperties, Object, ObjectBuilder, OneOfBuilder, Ref, Schema, SchemaType, Type,
};
use utoipa::openapi::security::{ApiKey, ApiKeyValue, HttpAuthScheme, HttpBuilder, SecurityScheme};
use utoipa::openapi::RefOr;
use utoipa::{Modify, OpenApi};

use crate::learn::profile::LearnerProfile;
use crate::learn::tunables::{AppliesWhen, LearnerSetup, TunableKind, LEARNER_TUNABLES};
use crate::service::params::{json_of, ACTION_MODE_NAMES, MAX_SEED, SESSION_ONLY_KEYS};
use crate::service::routes::{
    not_only_blanks_pattern, EPISODE_MODE_NAMES, MAX_EPISODE_STEPS, MAX_SPEED, MAX_UTTERANCE_CHARS,
};

use crate::service::audio_file::{AudioRecognitionWire, MAX_WAV_BYTES};

/// The shortest WAV file with a sample: a 44-byte PCM header and one 16-bit
/// sample.
const SHORTEST_WAV_BYTES: usize = 46;
use crate::service::error::{ErrorBody, ErrorDetail};
use crate::service::wire::{
    ComponentWire, CreateSessionRequest, DatabaseHealth, DefaultMaxStepsWire, EpisodeSummary,
    GoalWire, GuessWire, Health, InterpretationKindWire, InterpretationWire, LanguageWire,
    LaserPreviewWire, LimitsWire, PolicyWire, PreviewWorldRequest, QValuesWire, RobotWire,
    ServerWire, SessionCreated, SessionStatus, StartEpisodeRequest, StartWire, StateWire, StepWire,
    UploadWorldRequest, UtteranceRequest, VocabularyEntryWire, VocabularyWire, WorldPreviewWire,
    WorldWire,
};

/// The API's description.
#[derive(OpenApi)]
#[openapi(
    info(title = "teachbot", description = "Teach a simulated robot a navigation task by voice"),
    paths(
        crate::service::routes::healthz,
        crate::service::routes::server_description,
        crate::service::routes::create_session,
        crate::service::routes::get_session,
        crate::service::routes::start_episode,
        crate::service::routes::stop_episode,
        crate::service::routes::list_episodes,
        crate::service::routes::episode_steps,
        crate::service::routes::policy,
        crate::service::routes::get_state,
        crate::service::routes::post_utterance,
        crate::service::routes::list_worlds,
        crate::service::world_routes::upload_world,
        crate::service::world_routes::preview_world,
        crate::service::world_routes::delete_world,
        crate::service::routes::get_vocabulary,
        crate::service::ws::session_socket,
        crate::service::listen::session_listen,
        crate::service::audio_file::post_audio,
    ),
    components(schemas(
        CreateSessionRequest, SessionCreated, SessionStatus, StartEpisodeRequest, EpisodeSummary,
        StepWire, ComponentWire, PolicyWire, StateWire, QValuesWire, UtteranceRequest,
        InterpretationWire, InterpretationKindWire, GuessWire, WorldWire, Health, DatabaseHealth, ErrorBody, ErrorDetail, AudioRecognitionWire,
        VocabularyWire, VocabularyEntryWire, ServerWire, LanguageWire, RobotWire, LimitsWire,
        DefaultMaxStepsWire, UploadWorldRequest, PreviewWorldRequest, StartWire, GoalWire,
        WorldPreviewWire, LaserPreviewWire
    )),
    modifiers(
        &TokenSchemes,
        &SessionParamsSchema,
        &RequestLimits,
        &SessionRouteAnswers
    )
)]
pub struct ApiDoc;

/// Declares how a session's token is carried: `Authorization: Bearer` on
/// every route, or `?token=` on the two WebSockets, since a browser cannot
/// set a header on a WebSocket.
struct TokenSchemes;

impl Modify for TokenSchemes {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        let components = openapi.components.get_or_insert_with(Default::default);
        components.add_security_scheme(
            "bearer",
            SecurityScheme::Http(
                HttpBuilder::new()
                    .scheme(HttpAuthScheme::Bearer)
                    .description(Some("the `token` of `POST /api/sessions`"))
                    .build(),
            ),
        );
        components.add_security_scheme(
            "token_query",
            SecurityScheme::ApiKey(ApiKey::Query(ApiKeyValue::with_description(
                "token",
                "the session's `token`, or on `/ws` its `watch_token`",
            ))),
        );
    }
}

/// What one server offers: the only worlds and languages its requests may
/// name, so its document is as strict as its validation.
#[derive(Clone, Debug)]
pub struct ServerOffer {
    /// World names, as `GET /api/worlds` lists them.
    pub worlds: Vec<String>,
    /// Languages sessions may use (those with a vocabulary).
    pub languages: Vec<String>,
}

impl Modify for ServerOffer {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        let components = openapi.components.get_or_insert_with(Default::default);
        if let Some(RefOr::T(Schema::Object(request))) =
            components.schemas.get_mut("CreateSessionRequest")
        {
            if let Some(RefOr::T(Schema::Object(world))) = request.properties.get_mut("world") {
                world.enum_values = Some(
                    self.worlds
                        .iter()
                        .map(|name| name.as_str().into())
                        .collect(),
                );
            }
            if let Some(RefOr::T(Schema::Object(language))) = request.properties.get_mut("language")
            {
                language.schema_type = SchemaType::from_iter([Type::String, Type::Null]);
                let mut names: Vec<serde_json::Value> = self
                    .languages
                    .iter()
                    .map(|name| name.as_str().into())
                    .collect();
                names.push(serde_json::Value::Null);
                language.enum_values = Some(names);
            }
        }
        let languages = ObjectBuilder::new()
            .schema_type(Type::String)
            .enum_values(Some(self.languages.iter().map(String::as_str)))
            .build();
        if let Some(operation) = openapi
            .paths
            .paths
            .get_mut("/api/vocabularies/{language}")
            .and_then(|item| item.get.as_mut())
        {
            set_parameter_schema(operation, "language", Schema::Object(languages));
        }
    }
}

/// The document of a server that offers `offer`, as JSON.
pub fn openapi_document(offer: &ServerOffer) -> serde_json::Value {
    let mut document = ApiDoc::openapi();
    offer.modify(&mut document);
    // Cannot fail: the document is strings, numbers and maps keyed by strings.
    let mut json = serde_json::to_value(document).unwrap_or_default();
    add_session_links(&mut json);
    add_tunable_conditions(&mut json);
    describe_wav_body(&mut json);
    json
}

/// `POST /audio` takes a file: bytes, which utoipa would write as an array
/// of integers for the handler's `Vec<u8>`. The shortest WAV with a sample
/// is 46 bytes (a 44-byte PCM header and one 16-bit sample); the longest the
/// server reads is [`MAX_WAV_BYTES`].
fn describe_wav_body(document: &mut serde_json::Value) {
    if let Some(schema) = document
        .pointer_mut("/paths/~1api~1sessions~1{id}~1audio/post/requestBody/content/audio~1wav")
    {
        schema["schema"] = serde_json::json!({
            "type": "string",
            "format": "binary",
            "minLength": SHORTEST_WAV_BYTES,
            "maxLength": MAX_WAV_BYTES,
            "description": "a WAV file of 16-bit PCM, 8 to 48 kHz, any channels, at most 60 s",
        });
    }
}

/// Says in `SessionParams` when a tunable that does not always apply may be
/// given (`applies_when` in [`LEARNER_TUNABLES`]): with its condition's key
/// given that value, or not given while the profile's default has it. In
/// the JSON, since utoipa's schemas have no `if`, `then` or `not`.
fn add_tunable_conditions(document: &mut serde_json::Value) {
    use serde_json::{json, Value};
    let mut conditions = Vec::new();
    for row in &LEARNER_TUNABLES {
        let Some(AppliesWhen::Tunable { key, value }) = row.applies_when else {
            continue;
        };
        let Some(condition) = LEARNER_TUNABLES.iter().find(|other| other.key == key) else {
            continue;
        };
        // Profiles whose default meets the condition, as `profile` says them.
        let mut by_default = Vec::new();
        for profile in LearnerProfile::ALL {
            if (condition.get)(&LearnerSetup::for_profile(profile)) != Some(value) {
                continue;
            }
            by_default.push(json!({"required": ["profile"], "properties": {"profile": {"const": profile.name()}}}));
            if profile == LearnerProfile::Teachbot {
                by_default.push(json!({"not": {"required": ["profile"]}}));
            }
        }
        let mut allowed =
            vec![json!({"required": [key], "properties": {key: {"const": json_of(value)}}})];
        if !by_default.is_empty() {
            allowed.push(json!({"not": {"required": [key]}, "anyOf": by_default}));
        }
        conditions.push(json!({
            "if": {"required": [row.key]},
            "then": {"anyOf": allowed},
        }));
    }
    if let Some(schema) = document
        .pointer_mut("/components/schemas/SessionParams")
        .and_then(Value::as_object_mut)
    {
        schema.insert("allOf".into(), Value::Array(conditions));
    }
}

fn set_parameter_schema(operation: &mut Operation, name: &str, schema: Schema) {
    if let Some(parameter) = operation
        .parameters
        .iter_mut()
        .flatten()
        .find(|parameter: &&mut Parameter| parameter.name == name)
    {
        parameter.schema = Some(schema.into());
    }
}

fn operations_mut(item: &mut PathItem) -> impl Iterator<Item = &mut Operation> {
    [
        &mut item.get,
        &mut item.post,
        &mut item.put,
        &mut item.delete,
    ]
    .into_iter()
    .flatten()
}

fn object_property<'a>(
    components: &'a mut utoipa::openapi::Components,
    schema: &str,
    property: &str,
) -> Option<&'a mut Object> {
    match components.schemas.get_mut(schema) {
        Some(RefOr::T(Schema::Object(object))) => match object.properties.get_mut(property) {
            Some(RefOr::T(Schema::Object(field))) => Some(field),
            _ => None,
        },
        _ => None,
    }
}

/// The ranges and names the handlers check, written into the request
/// schemas from the same constants, so a request the document allows is one
/// the server takes.
struct RequestLimits;

impl Modify for RequestLimits {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        let components = openapi.components.get_or_insert_with(Default::default);
        if let Some(mode) = object_property(components, "StartEpisodeRequest", "mode") {
            mode.enum_values = Some(EPISODE_MODE_NAMES.iter().map(|&name| name.into()).collect());
        }
        if let Some(speed) = object_property(components, "StartEpisodeRequest", "speed") {
            speed.minimum = Some(0.0.into());
            speed.maximum = Some(MAX_SPEED.into());
        }
        if let Some(max_steps) = object_property(components, "StartEpisodeRequest", "max_steps") {
            max_steps.minimum = Some(1.0.into());
            max_steps.maximum = Some((MAX_EPISODE_STEPS as f64).into());
        }
        if let Some(text) = object_property(components, "UtteranceRequest", "text") {
            text.max_length = Some(MAX_UTTERANCE_CHARS);
            text.pattern = Some(not_only_blanks_pattern());
        }
        let whole = |min: f64, max: f64| {
            ObjectBuilder::new()
                .schema_type(Type::Integer)
                .minimum(Some(min))
                .maximum(Some(max))
                .build()
        };
        for (path, parameter, schema) in [
            (
                "/api/sessions/{id}/ws",
                "laser_every",
                whole(0.0, u32::MAX as f64),
            ),
            (
                "/api/sessions/{id}/episodes/{n}/steps",
                "n",
                whole(1.0, MAX_SEED as f64),
            ),
            (
                "/api/sessions/{id}/states/{state}",
                "state",
                whole(0.0, MAX_SEED as f64),
            ),
        ] {
            if let Some(operation) = openapi
                .paths
                .paths
                .get_mut(path)
                .and_then(|item| item.get.as_mut())
            {
                set_parameter_schema(operation, parameter, Schema::Object(schema));
            }
        }
    }
}

/// Adds links from `POST /api/sessions` to every route of the session it
/// made: the `id` into the path and the `token` into the header (or the
/// query, on the WebSockets), so a client that follows the document, or
/// schemathesis's stateful phase, reaches a real session. Written into the
/// JSON because utoipa's `Link` spells its fields `operation_id` and
/// `request_body` where OpenAPI says `operationId` and `requestBody`.
fn add_session_links(document: &mut serde_json::Value) {
    use serde_json::{json, Map, Value};
    let mut links = Map::new();
    for (path, item) in document["paths"].as_object().into_iter().flatten() {
        if !path.starts_with("/api/sessions/{id}") {
            continue;
        }
        for operation in item.as_object().into_iter().flatten().map(|(_, op)| op) {
            let Some(operation_id) = operation["operationId"].as_str() else {
                continue;
            };
            let token_in_query = operation["security"]
                .as_array()
                .into_iter()
                .flatten()
                .any(|requirement| requirement.get("token_query").is_some());
            let token = if token_in_query {
                ("query.token", "$response.body#/token")
            } else {
                ("header.Authorization", "Bearer {$response.body#/token}")
            };
            links.insert(
                operation_id.to_string(),
                json!({
                    "operationId": operation_id,
                    "description": format!("{path} of the session just made"),
                    "parameters": {"path.id": "$response.body#/id", token.0: token.1},
                }),
            );
        }
    }
    if let Some(created) = document
        .pointer_mut("/paths/~1api~1sessions/post/responses/201")
        .and_then(Value::as_object_mut)
    {
        created.insert("links".into(), Value::Object(links));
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
                .maximum(Some(MAX_SEED as f64))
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
/// statuses: 401 for a token that opens no session, 404 for a session that
/// does not exist or is not the token's (`registry::authorize`) and 503 when
/// it must be loaded while every loaded session is busy or the database
/// takes no writes; and on every route with a JSON body, 413 for one over
/// the body limit. So no route can leave them out.
struct SessionRouteAnswers;

impl Modify for SessionRouteAnswers {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        use utoipa::openapi::content::Content;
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
            let of_a_session = path.starts_with("/api/sessions/{id}");
            for operation in operations_mut(item) {
                let takes_json = operation
                    .request_body
                    .as_ref()
                    .is_some_and(|body| body.content.contains_key("application/json"));
                let answers = &mut operation.responses.responses;
                if takes_json {
                    answers
                        .entry("413".into())
                        .or_insert_with(|| error("the body is over the route's size limit").into());
                }
                if !of_a_session {
                    continue;
                }
                answers
                    .entry("401".into())
                    .or_insert_with(|| error("no token, or one that opens no session").into());
                answers
                    .entry("404".into())
                    .or_insert_with(|| error("no such session for this token").into());
                answers.entry("503".into()).or_insert_with(|| {
                    error(
                        "the session must be loaded while every loaded session is busy, \
                         or the database takes no writes",
                    )
                    .into()
                });
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::interpret::InterpretationKind;
    use crate::worlds::BUILTIN_WORLD_NAMES;

    fn openapi_json() -> serde_json::Value {
        openapi_document(&ServerOffer {
            worlds: BUILTIN_WORLD_NAMES
                .iter()
                .map(|name| name.to_string())
                .collect(),
            languages: vec!["en".into(), "ko".into()],
        })
    }

    #[test]
    fn a_servers_document_names_only_the_worlds_and_languages_it_offers() {
        let document = openapi_json();
        let request = &document["components"]["schemas"]["CreateSessionRequest"]["properties"];
        assert_eq!(
            request["world"]["enum"],
            serde_json::json!(BUILTIN_WORLD_NAMES)
        );
        assert_eq!(
            request["language"]["enum"],
            serde_json::json!(["en", "ko", null])
        );
        let vocabulary = &document["paths"]["/api/vocabularies/{language}"]["get"];
        assert_eq!(
            vocabulary["parameters"][0]["schema"]["enum"],
            serde_json::json!(["en", "ko"]),
            "{vocabulary}"
        );
    }

    #[test]
    fn creating_a_session_links_to_every_route_of_it_with_its_token() {
        let document = openapi_json();
        let links = document["paths"]["/api/sessions"]["post"]["responses"]["201"]["links"]
            .as_object()
            .expect("links on 201")
            .clone();
        let paths = document["paths"].as_object().expect("paths");
        let mut session_operations = 0;
        for (path, item) in paths
            .iter()
            .filter(|(path, _)| path.starts_with("/api/sessions/{id}"))
        {
            for operation in item.as_object().expect("a path item").values() {
                let id = operation["operationId"].as_str().expect("an operationId");
                let link = &links[id];
                assert_eq!(link["operationId"], id, "{path}: {link}");
                assert_eq!(
                    link["parameters"]["path.id"], "$response.body#/id",
                    "{link}"
                );
                let token_in_query = path.ends_with("/ws") || path.ends_with("/listen");
                if token_in_query {
                    assert_eq!(link["parameters"]["query.token"], "$response.body#/token");
                } else {
                    assert_eq!(
                        link["parameters"]["header.Authorization"],
                        "Bearer {$response.body#/token}"
                    );
                }
                session_operations += 1;
            }
        }
        assert_eq!(links.len(), session_operations);
        let schemes = &document["components"]["securitySchemes"];
        assert_eq!(schemes["token_query"]["in"], "query", "{schemes}");
        assert_eq!(schemes["token_query"]["name"], "token", "{schemes}");
        let socket = &document["paths"]["/api/sessions/{id}/ws"]["get"];
        assert!(socket["responses"].get("400").is_some(), "{socket}");
        assert!(
            socket["parameters"]
                .as_array()
                .expect("parameters")
                .iter()
                .all(|parameter| parameter["name"] != "token"),
            "the token is a security scheme, not a parameter: {socket}"
        );
    }

    #[test]
    fn every_route_of_a_session_documents_401_and_404() {
        let document = openapi_json();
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
        let document = openapi_json();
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
        let document = openapi_json();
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
