"""``synth studio``: a live larynx in the browser (docs/studio.md).

:mod:`synth.studio.live` is the incremental synthesizer (one per client: the Engine stepped in
short blocks, its inputs held between them); :mod:`synth.studio.server` the Starlette server, its
page (``static/``), its WebSocket stream and the plain API.  Importing this package imports
neither (the server's libraries are loaded only by ``synth studio``).
"""
