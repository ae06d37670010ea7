//! Every localization method by its Table III name (filled once the baselines registry lands).
