//! The end-to-end suites, one module each, in one test binary: every
//! separate binary under `tests/` is its own link of the whole server with
//! thin LTO (about two minutes each on CI's two cores), and one binary also
//! lets a suite waiting on a real-time session overlap another's compute.
//! Run one suite with `cargo test --release -p teachbot-e2e --test e2e <suite>::`.

mod api_document;
mod experiment_cli;
mod page_assets;
mod page_browser;
mod page_modules;
mod page_new_world;
mod proxy_nginx;
mod scale_postgres;
mod service_bad_input;
mod service_crash;
mod service_crash_rounds;
mod service_disconnect;
mod service_errors;
mod service_forget;
mod service_limits;
mod service_metrics;
mod service_security;
mod service_storage_faults;
mod service_teaching;
mod service_voice;
mod service_voice_people;
mod service_world_dir;
mod service_world_upload;
