"""What a validation report does unless told otherwise: its Monte Carlo size and the event
flags that leave an event out.

A module of its own, with no imports, so that both the report (``toolkit.report``) and the
command line (``toolkit.cli.report``, whose ``--help`` must not wait for the report's imports)
read them from below: nothing imports the layer above it (DESIGN.md).
"""

#: Monte Carlo samples per engaging torque when --n-mc is not given, and build_report's default
#: (docs/validation.md Sec. 10 says when more are needed; the report names the number that
#: decides an unresolved criterion)
DEFAULT_N_MC = 2000

#: Event flags (``ingest.events``) that make an amplitude unusable, so the event is left out of
#: the validation and listed as excluded: saturated (under-read peak), samples missing in the
#: window, the record ending inside the window (the transient not seen whole), two
#: engagements too close to resolve (the amplitude is the pair's, not one engagement's), a
#: step that sheds load (a trip, or runs joined end to end: not an engagement at all), a
#: pre-event level that bends or swings under the event by more than 2 % of its peak, or a
#: load ramp that starts or ends with it (the amplitude is measured from a level that is not
#: the one under the peak: a 0.5 Hz swing read a 20 N·m peak as 10.3-34 N·m, a 30 N·m/s ramp
#: starting with it 25-30 N·m), a transient whose estimate does not follow its window
#: (a mode beyond the fit's and the filter's reach, crests the despiker removed: a 250 Hz
#: ringing at 1 kHz read 0.6 of its peak, docs/amplitude.md), or a transient whose recording
#: has speed channels that show no catching-up of the driving side (an end stop's contact, a
#: load bump: not an engagement, or speeds not to be trusted).
EXCLUDE_FLAGS = ("clipped", "dropout", "truncated", "merged_suspect", "unloading",
                 "unsteady_pre", "fit_poor", "no_sync")
