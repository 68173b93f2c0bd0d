//! What `POST /predict` reads: the image (a PNG/JPEG body, or base64 in a JSON body) and the
//! options that say how the predicted segments become the answered motion.

use axum::http::{header, HeaderMap, Uri};
use base64::Engine;
use dmp::{ExecutorConfig, JoiningKind};
use evaluation::SwitchRequest;
use serde::Deserialize;

use crate::error::RequestError;

/// How the answer's motion is made from the predicted segments.
///
/// Without `joining` the used segments are rolled out offline, each from its own predicted
/// start (the paper); with it they run through the online executor (`dmp::Executor`), as
/// `dsdnet predict --joining` does.
///
/// ```
/// let o = serve::PredictOptions::from_query(Some("joining=smooth&switch_at=0.8")).unwrap();
/// assert_eq!(o.joining, Some(dmp::JoiningKind::Smooth));
/// let err = serve::PredictOptions::from_query(Some("jointing=stop")).unwrap_err();
/// assert!(err.message.contains("unknown option `jointing`"));
/// let err = serve::PredictOptions::from_query(Some("rate=500")).unwrap_err();
/// assert!(err.message.contains("rate needs joining"));
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PredictOptions {
    /// `stop` or `smooth`: execute the segments online (default: the offline roll-out).
    pub joining: Option<JoiningKind>,
    /// Smooth joining's switch point: a share of each roll-out, or arrival (default: the
    /// task's).
    pub switch_at: Option<SwitchRequest>,
    /// The executor's controller rate in Hz (default: the DMP's `1 / dt`).
    pub rate: Option<f64>,
    /// Whether the answer holds the motion's rows (default: yes; without them only the
    /// segments, the step count and the timing).
    pub motion: bool,
}

/// The options as the query string or the JSON body spells them.
#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct WireOptions {
    joining: Option<String>,
    switch_at: Option<WireSwitch>,
    arrive_within: Option<f64>,
    via_within: Option<f64>,
    rate: Option<f64>,
    motion: Option<bool>,
}

/// `0.7` or `"arrive"` (or `"0.7"` from a query string).
#[derive(Deserialize)]
#[serde(untagged)]
enum WireSwitch {
    Share(f64),
    Text(String),
}

impl WireOptions {
    fn resolve(self) -> Result<PredictOptions, RequestError> {
        let bad = RequestError::unprocessable;
        let joining = self
            .joining
            .map(|j| j.parse::<JoiningKind>())
            .transpose()
            .map_err(|e| bad(e.to_string()))?;
        let switch_at = match self.switch_at {
            None => None,
            Some(WireSwitch::Share(p)) => Some(SwitchRequest::Phase(p)),
            Some(WireSwitch::Text(t)) => Some(t.parse::<SwitchRequest>().map_err(bad)?),
        };
        let switch_at =
            SwitchRequest::with_distance(switch_at, self.arrive_within, self.via_within)
                .map_err(|e| bad(e.to_string()))?;
        if joining.is_none() {
            for (given, name) in [
                (switch_at.is_some(), "switch_at"),
                (self.rate.is_some(), "rate"),
            ] {
                if given {
                    return Err(bad(format!(
                        "{name} needs joining (stop or smooth): without it the segments are rolled out offline"
                    )));
                }
            }
        }
        Ok(PredictOptions {
            joining,
            switch_at,
            rate: self.rate,
            motion: self.motion.unwrap_or(true),
        })
    }
}

impl PredictOptions {
    /// The options of a query string (`joining=stop&rate=500`); an unknown or unreadable
    /// option is a 400, a value out of range a 422.
    pub fn from_query(query: Option<&str>) -> Result<Self, RequestError> {
        let uri: Uri = format!("/predict?{}", query.unwrap_or(""))
            .parse()
            .map_err(|_| RequestError::bad_request("the query string is not valid"))?;
        let wire = axum::extract::Query::<WireOptions>::try_from_uri(&uri)
            .map_err(|e| RequestError::bad_request(query_problem(&e.body_text())))?;
        wire.0.resolve()
    }

    /// The executor's configuration and controller step for a run of `world` whose DMPs step
    /// `dmp_dt`: `None` for the offline roll-out.
    pub fn plan(
        &self,
        world: &tasks::WorldConfig,
        dmp_dt: f64,
    ) -> Result<Option<(ExecutorConfig, f64)>, RequestError> {
        let bad = |e: String| RequestError::unprocessable(e);
        let Some(options) = evaluation::executor_options(self.joining, self.switch_at, world)
            .map_err(|e| bad(format!("joining / switch_at: {e}")))?
        else {
            return Ok(None);
        };
        options.validate().map_err(|e| bad(e.to_string()))?;
        let dt = evaluation::controller_step(self.rate, dmp_dt).map_err(|e| bad(e.to_string()))?;
        Ok(Some((options, dt)))
    }
}

/// serde's message for a query, in the words of this protocol.
fn query_problem(text: &str) -> String {
    let text = text
        .trim_start_matches("Failed to deserialize query string: ")
        .replace("unknown field", "unknown option");
    format!("query string: {text}")
}

/// A request's image bytes and options, before the image is decoded.
pub struct Incoming {
    /// PNG or JPEG bytes.
    pub image: Vec<u8>,
    /// How the motion is made.
    pub options: PredictOptions,
}

/// Reads a `POST /predict` body: JSON (`Content-Type: application/json`, the options beside
/// the image) or an image (`image/png`, `image/jpeg`, `application/octet-stream` or none;
/// the options in the query string).
pub fn read(
    headers: &HeaderMap,
    query: Option<&str>,
    body: Vec<u8>,
) -> Result<Incoming, RequestError> {
    let kind = headers
        .get(header::CONTENT_TYPE)
        .map(|v| v.to_str().unwrap_or("?").to_ascii_lowercase());
    let essence = kind
        .as_deref()
        .map(|k| k.split(';').next().unwrap_or("").trim().to_owned());
    // curl's --data-binary says application/x-www-form-urlencoded: any type but JSON is
    // read as an image (its own header tells PNG from JPEG), and a body that opens like JSON
    // with no type given is read as JSON.
    let looks_json = || body.iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'{');
    let json = match essence.as_deref() {
        Some("application/json") => true,
        None => looks_json(),
        _ => false,
    };
    if json {
        if query.is_some_and(|q| !q.is_empty()) {
            return Err(RequestError::bad_request(
                "a JSON request gives its options in the body, not the query string",
            ));
        }
        return read_json(&body);
    }
    match essence.as_deref() {
        Some(other) if other.starts_with("text/") || other.starts_with("multipart/") => {
            Err(RequestError::unsupported(format!(
                "Content-Type {other}: send the image itself (image/png, image/jpeg) or application/json"
            )))
        }
        _ => Ok(Incoming {
            image: body,
            options: PredictOptions::from_query(query)?,
        }),
    }
}

fn read_json(body: &[u8]) -> Result<Incoming, RequestError> {
    let bad = |e: String| {
        RequestError::bad_request(format!(
            "JSON body: {}",
            e.replace("unknown field", "unknown option")
        ))
    };
    let mut fields: serde_json::Map<String, serde_json::Value> =
        serde_json::from_slice(body).map_err(|e| bad(e.to_string()))?;
    let image = match fields.remove("image") {
        Some(serde_json::Value::String(text)) => text,
        Some(_) => return Err(bad("image must be a base64 string".into())),
        None => return Err(bad("missing field `image`".into())),
    };
    let image = base64::engine::general_purpose::STANDARD
        .decode(image.as_bytes())
        .map_err(|e| RequestError::bad_request(format!("JSON body: image is not base64: {e}")))?;
    let options: WireOptions = serde_json::from_value(serde_json::Value::Object(fields))
        .map_err(|e| bad(e.to_string()))?;
    Ok(Incoming {
        image,
        options: options.resolve()?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn json(text: &str) -> Result<Incoming, RequestError> {
        let mut headers = HeaderMap::new();
        headers.insert(header::CONTENT_TYPE, "application/json".parse().unwrap());
        read(&headers, None, text.as_bytes().to_vec())
    }

    #[test]
    fn json_bodies_carry_the_image_and_the_options() {
        let got = json(r#"{"image": "iVBORw0K", "joining": "smooth", "switch_at": "arrive", "arrive_within": 0.02, "via_within": 0.05}"#).unwrap();
        assert_eq!(&got.image[..4], b"\x89PNG");
        assert_eq!(got.options.joining, Some(JoiningKind::Smooth));
        assert_eq!(
            got.options.switch_at,
            Some(SwitchRequest::Arrive {
                within: Some(0.02),
                via_within: Some(0.05)
            })
        );
        assert!(got.options.motion);
    }

    #[test]
    fn bad_json_is_refused_with_one_message() {
        let cases = [
            ("{\"image\": ", "JSON body: EOF"),
            (r#"{"image": "AA==", "speed": 2}"#, "unknown option `speed`"),
            (r#"{"image": "@@"}"#, "not base64"),
            (
                r#"{"image": "AA==", "joining": "jump"}"#,
                "unknown joining 'jump'",
            ),
            (
                r#"{"image": "AA==", "switch_at": 0.5}"#,
                "switch_at needs joining",
            ),
            (r#"{"joining": "stop"}"#, "missing field `image`"),
        ];
        for (body, text) in cases {
            let err = json(body).err().unwrap();
            assert!(err.message.contains(text), "{body}: {}", err.message);
            assert!(err.status.is_client_error());
        }
    }

    #[test]
    fn query_options_and_content_types() {
        let o = PredictOptions::from_query(Some("joining=stop&rate=250&motion=false")).unwrap();
        assert_eq!(o.rate, Some(250.0));
        assert!(!o.motion);
        assert!(PredictOptions::from_query(Some("rate=fast")).is_err());
        let mut headers = HeaderMap::new();
        headers.insert(header::CONTENT_TYPE, "text/plain".parse().unwrap());
        let err = read(&headers, None, vec![]).err().unwrap();
        assert_eq!(err.status.as_u16(), 415);
    }

    #[test]
    fn plans_follow_the_cli_rules() {
        let world = tasks::TaskKind::Cutting.world();
        let none = PredictOptions::default();
        assert!(none.plan(&world, 0.01).unwrap().is_none());
        let stop = PredictOptions::from_query(Some("joining=stop&rate=0.5")).unwrap();
        assert!(stop
            .plan(&world, 0.01)
            .unwrap_err()
            .message
            .contains("rate"));
        let bad = PredictOptions::from_query(Some("joining=stop&switch_at=0.5")).unwrap();
        assert!(bad.plan(&world, 0.01).is_err());
    }
}
