//! Start-up checks of the security parts of a Zenoh configuration ([`check_security`]): every file
//! the TLS and user/password sections name is readable, a `quic/` endpoint (TLS 1.3 inside QUIC)
//! has the certificates it needs, a `tls/` endpoint is refused with the reason, and every
//! access-control policy names subjects and rules that exist. Zenoh finds most of these only when
//! a link opens, with a message that names neither the file nor the key; here each is a one-line
//! error naming both, before anything is started.
//!
//! Why `quic/` and not `tls/`: Zenoh 1.10's TLS link reads and writes one rustls stream from two
//! tasks at once through an `UnsafeCell` (eclipse-zenoh/zenoh#2557, open). Under a trial's traffic,
//! which goes both ways all the time, that corrupts memory: in this project's tests a node died of
//! SIGILL at tick 31, and another run lost a session with "handshake not complete" at tick 180.
//! The QUIC link keeps its send and receive streams apart, reads the same `transport/link/tls`
//! section (certificates, `enable_mtls`) and gives the access control the same certificate
//! common name, so it is the secured transport here, and the `tls` link is not built.

use super::TransportError;
use serde_json::Value;
use std::path::Path;

/// The keys of a Zenoh configuration that hold a path to a file this project's deployments use
/// (`deploy/zenoh/router.json5` and `client.json5`).
pub const FILE_KEYS: [&str; 6] = [
    "transport/link/tls/root_ca_certificate",
    "transport/link/tls/listen_certificate",
    "transport/link/tls/listen_private_key",
    "transport/link/tls/connect_certificate",
    "transport/link/tls/connect_private_key",
    "transport/auth/usrpwd/dictionary_file",
];

fn value(config: &zenoh::Config, key: &str) -> Value {
    config.get_json(key).ok().and_then(|s| serde_json::from_str(&s).ok()).unwrap_or(Value::Null)
}

fn error(origin: &str, key: &str, what: impl std::fmt::Display) -> TransportError {
    TransportError::Config(format!("{origin}: {key}: {what}"))
}

/// Checks the security parts of `config`, read from `origin` (a file name, for the messages),
/// whose session will listen on `listen` and connect to `connect`.
pub fn check_security(
    origin: &str,
    config: &zenoh::Config,
    listen: &[String],
    connect: &[String],
) -> Result<(), TransportError> {
    for key in FILE_KEYS {
        match value(config, key) {
            Value::Null => {}
            Value::String(path) => {
                std::fs::File::open(Path::new(&path))
                    .map_err(|e| error(origin, key, format!("\"{path}\": {e}")))?;
            }
            other => return Err(error(origin, key, format!("a file path was expected, got {other}"))),
        }
    }
    let endpoints = |key: &str, given: &[String]| -> Vec<String> {
        if !given.is_empty() {
            return given.to_vec();
        }
        match value(config, key) {
            Value::Array(items) => items.iter().filter_map(|v| v.as_str().map(str::to_string)).collect(),
            // A mode-dependent list ({router: [...], peer: [...]}): every one.
            Value::Object(by_mode) => by_mode
                .values()
                .filter_map(Value::as_array)
                .flatten()
                .filter_map(|v| v.as_str().map(str::to_string))
                .collect(),
            _ => Vec::new(),
        }
    };
    for e in endpoints("listen/endpoints", listen).iter().chain(&endpoints("connect/endpoints", connect)) {
        if e.starts_with("tls/") {
            return Err(TransportError::Config(format!(
                "{origin}: endpoint \"{e}\": tls/ links are not built in, because Zenoh 1.10's TLS link is unsound under traffic both ways (eclipse-zenoh/zenoh#2557); use quic/ (the same certificates, the same transport/link/tls section)"
            )));
        }
    }
    let quic = |e: &String| e.starts_with("quic/");
    let present = |key: &str| !value(config, key).is_null();
    let mtls = value(config, "transport/link/tls/enable_mtls") == Value::Bool(true);
    if endpoints("listen/endpoints", listen).iter().any(quic) {
        for key in ["transport/link/tls/listen_certificate", "transport/link/tls/listen_private_key"] {
            if !present(key) {
                return Err(error(origin, key, "missing: a quic/ listen endpoint needs it"));
            }
        }
        if mtls && !present("transport/link/tls/root_ca_certificate") {
            return Err(error(
                origin,
                "transport/link/tls/root_ca_certificate",
                "missing: enable_mtls checks clients against it",
            ));
        }
    }
    if endpoints("connect/endpoints", connect).iter().any(quic) {
        if !present("transport/link/tls/root_ca_certificate") {
            return Err(error(
                origin,
                "transport/link/tls/root_ca_certificate",
                "missing: a quic/ connect endpoint checks the router's certificate against it",
            ));
        }
        if mtls {
            for key in ["transport/link/tls/connect_certificate", "transport/link/tls/connect_private_key"] {
                if !present(key) {
                    return Err(error(origin, key, "missing: with enable_mtls the router asks for it"));
                }
            }
        }
    }
    check_access_control(origin, &value(config, "access_control"))
}

/// Every policy of an enabled access control names subjects and rules that are defined.
fn check_access_control(origin: &str, acl: &Value) -> Result<(), TransportError> {
    if acl.get("enabled") != Some(&Value::Bool(true)) {
        return Ok(());
    }
    let ids = |section: &str| -> Vec<String> {
        acl.get(section)
            .and_then(Value::as_array)
            .map(|items| {
                items.iter().filter_map(|i| i.get("id").and_then(Value::as_str).map(str::to_string)).collect()
            })
            .unwrap_or_default()
    };
    let (subjects, rules) = (ids("subjects"), ids("rules"));
    let policies = acl.get("policies").and_then(Value::as_array).cloned().unwrap_or_default();
    for (i, policy) in policies.iter().enumerate() {
        let name = policy.get("id").and_then(Value::as_str).map_or(format!("#{i}"), |s| format!("\"{s}\""));
        for (field, known, what) in [("subjects", &subjects, "subject"), ("rules", &rules, "rule")] {
            let named = policy.get(field).and_then(Value::as_array).cloned().unwrap_or_default();
            for n in named.iter().filter_map(Value::as_str) {
                if !known.iter().any(|k| k == n) {
                    return Err(error(
                        origin,
                        &format!("access_control/policies/{field}"),
                        format!(
                            "policy {name} names the {what} \"{n}\", which access_control/{field} does not define"
                        ),
                    ));
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(json5: &str) -> zenoh::Config {
        zenoh::Config::from_json5(json5).unwrap()
    }

    #[test]
    fn a_missing_file_is_named_with_its_key() {
        let c = config(r#"{transport: {link: {tls: {root_ca_certificate: "/nonexistent/ca.pem"}}}}"#);
        let e = check_security("r.json5", &c, &[], &[]).unwrap_err().to_string();
        assert!(
            e.contains("r.json5: transport/link/tls/root_ca_certificate: \"/nonexistent/ca.pem\""),
            "{e}"
        );
    }

    #[test]
    fn tls_endpoints_need_their_certificates() {
        let c = config("{}");
        let e = check_security("c", &c, &["quic/127.0.0.1:0".into()], &[]).unwrap_err().to_string();
        assert!(e.contains("c: transport/link/tls/listen_certificate: missing"), "{e}");
        let e = check_security("c", &c, &[], &["quic/localhost:7447".into()]).unwrap_err().to_string();
        assert!(e.contains("root_ca_certificate: missing"), "{e}");
        let e = check_security("c", &c, &[], &["tls/localhost:7447".into()]).unwrap_err().to_string();
        assert!(
            e.contains("c: endpoint \"tls/localhost:7447\": tls/ links are not built in")
                && e.contains("#2557"),
            "{e}"
        );
        // Plain TCP needs nothing.
        check_security("c", &c, &["tcp/127.0.0.1:0".into()], &["tcp/127.0.0.1:1".into()]).unwrap();
        // The endpoints of the file count when none is given.
        let f = config(r#"{connect: {endpoints: ["quic/localhost:7447"]}}"#);
        assert!(check_security("c", &f, &[], &[]).is_err());
    }

    #[test]
    fn an_unknown_acl_subject_or_rule_is_named() {
        let acl = |policy: &str| {
            config(&format!(
                r#"{{access_control: {{enabled: true, default_permission: "deny",
                rules: [{{id: "r1", permission: "allow", messages: ["put"], key_exprs: ["a/**"]}}],
                subjects: [{{id: "s1", usernames: ["u"]}}], policies: [{policy}]}}}}"#
            ))
        };
        check_security("a", &acl(r#"{id: "p", subjects: ["s1"], rules: ["r1"]}"#), &[], &[]).unwrap();
        let e = check_security("a", &acl(r#"{id: "p", subjects: ["s2"], rules: ["r1"]}"#), &[], &[])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("a: access_control/policies/subjects: policy \"p\" names the subject \"s2\""),
            "{e}"
        );
        let e = check_security("a", &acl(r#"{subjects: ["s1"], rules: ["r9"]}"#), &[], &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("policy #0 names the rule \"r9\""), "{e}");
    }

    #[test]
    fn the_shipped_router_configuration_parses_and_its_policies_hold() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/deploy/zenoh/router.json5");
        let c = zenoh::Config::from_file(path).unwrap();
        check_access_control("router.json5", &value(&c, "access_control")).unwrap();
        // Its files are under /etc/explore/tls, which a test machine does not have.
        let e = check_security("router.json5", &c, &[], &[]).unwrap_err().to_string();
        assert!(
            e.contains("router.json5: transport/link/tls/root_ca_certificate: \"/etc/explore/tls/ca.pem\""),
            "{e}"
        );
    }
}
