"""trlang: a multi-tasking teleo-reactive language and the cognitive hierarchy it runs in."""
