// The Java side of parsurg's interop tests, run against Debian's lcm.jar and lcm-gen's Java classes
// (compiled at test time). Classes are found the way lcm-spy finds them: lcm.spy.LCMTypeDatabase
// scans the class path for LCMEncodable classes and indexes them by fingerprint.
//
//   java LcmCheck log FILE        read FILE with lcm.logging.Log; decode, re-encode and compare every event
//   java LcmCheck live URL N [CHANNELS]  subscribe to everything on URL; exit once N distinct types
//                                 have decoded (and every channel of the comma-separated list was heard)
//
// Output: one line "OK CHANNEL CLASS" per decoded event, then "decoded N"; exit 1 on any failure.
import java.io.ByteArrayInputStream;
import java.io.ByteArrayOutputStream;
import java.io.DataInputStream;
import java.io.DataOutputStream;
import java.io.EOFException;
import java.util.Arrays;
import java.util.Set;
import java.util.TreeSet;

import lcm.lcm.LCM;
import lcm.lcm.LCMDataInputStream;
import lcm.lcm.LCMEncodable;
import lcm.lcm.LCMSubscriber;
import lcm.logging.Log;
import lcm.spy.LCMTypeDatabase;

public class LcmCheck {
    static final LCMTypeDatabase TYPES = new LCMTypeDatabase();

    /** Decodes one message with the class spy's database names for its fingerprint; null if unknown. */
    static String decode(String channel, byte[] data) throws Exception {
        long fingerprint = new DataInputStream(new ByteArrayInputStream(data)).readLong();
        Class<?> cls = TYPES.getClassByFingerprint(fingerprint);
        if (cls == null) {
            System.out.println("UNKNOWN " + channel + " fingerprint " + Long.toHexString(fingerprint));
            return null;
        }
        Object message = cls.getConstructor(byte[].class).newInstance((Object) data);
        ByteArrayOutputStream again = new ByteArrayOutputStream();
        ((LCMEncodable) message).encode(new DataOutputStream(again));
        if (!Arrays.equals(again.toByteArray(), data)) {
            System.out.println("MISMATCH " + channel + " " + cls.getName() + " re-encodes differently");
            return null;
        }
        System.out.println("OK " + channel + " " + cls.getName());
        return cls.getName();
    }

    static int checkLog(String path) throws Exception {
        Log log = new Log(path, "r");
        int decoded = 0, failed = 0;
        while (true) {
            Log.Event event;
            try {
                event = log.readNext();
            } catch (EOFException end) {
                break;
            }
            if (decode(event.channel, event.data) != null) decoded++; else failed++;
        }
        log.close();
        System.out.println("decoded " + decoded);
        return failed == 0 ? 0 : 1;
    }

    static int live(String url, int wanted, Set<String> channels) throws Exception {
        final Set<String> seen = new TreeSet<>();
        final Set<String> heard = new TreeSet<>();
        final int[] failed = {0};
        LCM lcm = new LCM(url);
        lcm.subscribeAll(new LCMSubscriber() {
            public void messageReceived(LCM lcm, String channel, LCMDataInputStream ins) {
                try {
                    byte[] data = new byte[ins.available()];
                    ins.readFully(data);
                    String name = decode(channel, data);
                    synchronized (seen) {
                        if (name != null) { seen.add(name); heard.add(channel); } else failed[0]++;
                        seen.notifyAll();
                    }
                } catch (Exception e) {
                    System.out.println("ERROR " + channel + " " + e);
                    synchronized (seen) { failed[0]++; seen.notifyAll(); }
                }
            }
        });
        System.out.println("ready");
        System.out.flush();
        long deadline = System.currentTimeMillis() + 30_000;
        synchronized (seen) {
            while ((seen.size() < wanted || !heard.containsAll(channels)) && failed[0] == 0
                    && System.currentTimeMillis() < deadline) {
                seen.wait(200);
            }
        }
        lcm.close();
        System.out.println("decoded " + seen.size());
        return seen.size() >= wanted && failed[0] == 0 ? 0 : 1;
    }

    public static void main(String[] args) throws Exception {
        Set<String> channels = new TreeSet<>();
        if (args.length > 3) channels.addAll(java.util.Arrays.asList(args[3].split(",")));
        int status = args[0].equals("log") ? checkLog(args[1]) : live(args[1], Integer.parseInt(args[2]), channels);
        System.out.flush();
        System.exit(status);
    }
}
