"""A ground station beside the bridge: the relay (relay.py), who may come through it
(admission.py), and what it refused (refusals.py); what may pass is mavlink/gcs_messages.py."""
