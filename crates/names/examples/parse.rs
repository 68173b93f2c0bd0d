//! A value enum of one's own with dsdnet's names: parsed from a flag or a file, listed in
//! the message when a name is unknown.
//!
//! `cargo run --release -p names --example parse -- cosine`

#[derive(
    Clone, Copy, Debug, PartialEq, strum::IntoStaticStr, strum::EnumIter, strum::VariantNames,
)]
#[strum(serialize_all = "kebab-case")]
enum Schedule {
    Plateau,
    Cosine,
    WarmRestarts,
}

names::impl_from_str!(Schedule, "schedule");

fn main() {
    let given = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "warm-restarts".into());
    for name in [given.as_str(), "linear"] {
        match name.parse::<Schedule>() {
            Ok(s) => println!("{name}: {s:?} (named {})", <&str>::from(s)),
            // unknown schedule 'linear' (expected plateau, cosine or warm-restarts)
            Err(e) => println!("{name}: {e}"),
        }
    }
}
