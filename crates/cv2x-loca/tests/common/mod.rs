//! What the facade's option tests share: the check that an option of CV2X-LOCA-RSS's
//! tracker is refused by every other method rather than ignored.

use cv2x_loca::model::MethodId;
use cv2x_loca::{Error, Localizer};

/// Asks every selectable method for a CV2X-LOCA-RSS option: `ask(localizer, true)` asks
/// for it, `ask(localizer, false)` does not. CV2X-LOCA-RSS and CV2X-LOCA-RSS-road accept
/// it; every other method refuses it with the error `refused` recognises (returning the
/// method it names), whose message names the CLI flag `flag`; not asking is fine for
/// every method.
pub fn only_the_raw_rss_methods_accept(
    flag: &str,
    ask: impl Fn(Localizer, bool) -> Result<Localizer, Error>,
    refused: impl Fn(&Error) -> Option<MethodId>,
) {
    for method in MethodId::selectable() {
        let Ok(localizer) = Localizer::new(method) else { continue };
        let asked = ask(localizer.clone(), true);
        match method {
            MethodId::Cv2xLocaRss | MethodId::Cv2xLocaRssRoad => assert!(asked.is_ok(), "{method}"),
            _ => {
                let err = asked.err().unwrap_or_else(|| panic!("{method} accepted {flag}"));
                assert_eq!(refused(&err), Some(method), "{method}: {err}");
                assert!(err.to_string().contains(flag), "{err}");
            }
        }
        assert!(ask(localizer, false).is_ok(), "{method} without {flag}");
    }
}
