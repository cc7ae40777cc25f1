"""What a plugin is written against: the contracts (:mod:`.problem`, :mod:`.solver`,
:mod:`.result`, :mod:`.solution`, :mod:`.budget`), the hooks (:mod:`.hookspecs`), the
registry that checks and finds plugins (:mod:`.registry`), and the bases that solver plugins
share (:mod:`.annealing`, :mod:`.miqp`). The conformance kit is :mod:`qvision.testing`."""
