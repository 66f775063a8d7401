"""``teleop-live bench``: the core step against bare pinocchio (:mod:`.core`), the live
server (:mod:`.live`), the split nodes (:mod:`.split`), the message encoders (:mod:`.encode`)
and hostile commands (:mod:`.flood`, :mod:`.hostile`)."""
