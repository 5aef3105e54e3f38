"""One router per resource: health, tasks, recordings, jobs, live."""
